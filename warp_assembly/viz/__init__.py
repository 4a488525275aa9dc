"""Rerun recordings of batches of assembly worlds."""
