"""The commit of the code a reproduction ran with."""

from __future__ import annotations

import subprocess
from pathlib import Path

from reproduction.plan import ROOT

#: folders of results kept in the repository (the archives, configs/reproduce.yaml): changes there are not code
RESULT_FOLDERS = ("results",)


def code_version(root: Path = ROOT) -> str:
    """The repository's commit, with ``+dirty`` when tracked files other than the results archives have uncommitted
    changes (an archive grows while a size runs), or ``unknown``."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                *[f":(exclude){f}" for f in RESULT_FOLDERS]],
                               cwd=root, capture_output=True, text=True).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
