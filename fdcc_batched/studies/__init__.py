"""The mapping studies of thesis section 5.2.2–5.2.6; each module has a config dataclass and ``run(cfg, out_dir)``."""
