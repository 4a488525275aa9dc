#!/usr/bin/env bash
# One install step for a fresh machine. torch first, pinned to the CPU wheel that lies on disk here, so
# that the project's `torch>=2.3` is already satisfied and pip pulls no multi-GB CUDA build.
# Elsewhere set TORCH_SPEC (e.g. TORCH_SPEC="torch" for the newest CUDA build).
set -euo pipefail
python -m pip install --quiet --disable-pip-version-check "${TORCH_SPEC:-torch==2.13.0}"
python -m pip install --quiet --disable-pip-version-check -e ".[dev]"
