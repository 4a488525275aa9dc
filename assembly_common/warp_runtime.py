"""Starting Warp's runtime quietly, so that a script's first screen belongs to its result.

Warp prints a banner when it initialises, one line per module it loads, and — from its native library,
past ``wp.config.quiet`` — a warning on every machine without a CUDA driver. Scripts call
:func:`init_warp` once, first thing; ``verbose=True`` (the scripts' ``verbose=true``) shows it all.
"""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

# what Warp's native library writes to stderr on a CPU-only machine: expected there, so not shown
_EXPECTED_NO_GPU = "Could not find or load the NVIDIA CUDA driver"


def init_warp(verbose: bool = False) -> None:
    """Initialise Warp, quiet unless ``verbose``.

    Quiet hides the banner, the module-load lines and the missing-CUDA-driver warning; anything else
    Warp writes to stderr while it starts (an error, an unexpected warning) is still shown, and an
    exception from the start propagates with that text printed first.
    """
    wp.config.quiet = not verbose  # older Warp; ignored by 1.20, which logs by level
    if hasattr(wp, "LOG_WARNING"):  # newer Warp logs by level: warnings and errors still show when quiet
        wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    if verbose:
        wp.init()
        return
    # the native warning is a C fprintf: only redirecting the file descriptor hides it
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            text = captured.read().decode(errors="replace")
            shown = [line for line in text.splitlines() if _EXPECTED_NO_GPU not in line and line.strip()]
            if shown:
                print("\n".join(shown), file=sys.stderr)
