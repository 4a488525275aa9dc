"""The control experiments of thesis section 5.2.7–5.2.9 (Fig. 5.15–5.19) and the contact-stability map.

Each module has a config dataclass (the fields of its ``configs/control/*.yaml``) and ``run(cfg, out_dir)``, which
writes ``results.json``, a CSV and a PNG into ``out_dir`` and returns the results; ``scripts/exp_*.py`` are the
Hydra entry points. See docs/fdcc_control.md.
"""
