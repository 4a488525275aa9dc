"""Teleoperation with a teach device (thesis section 3.2.3): device model, input devices, recording session."""
