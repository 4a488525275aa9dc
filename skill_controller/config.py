"""Plain-dict (Hydra) configuration of skill controllers, validated into the library's dataclasses."""

from __future__ import annotations

from pathlib import Path

from fdcc_batched.plant.servo import ServoConfig
from warp_assembly.sim.coupling import CouplingConfig

from .controller import SkillControllerConfig
from .plant import CellConfig
from .sensor import SensorConfig

ASSET_DIR = Path(__file__).resolve().parent / "assets"


def shipped_checkpoint(task: str) -> Path:
    """The skill shipped for ``task`` (``assets/<task>_skill.pt``, its sidecar ``<task>_skill.json``)."""
    path = ASSET_DIR / f"{task}_skill.pt"
    if not path.is_file():
        have = sorted(p.stem.removesuffix("_skill") for p in ASSET_DIR.glob("*_skill.pt"))
        raise FileNotFoundError(f"no shipped skill for task {task!r} (shipped: {have}); pass checkpoint=PATH of a "
                                f"scripts/train_skill.py run")
    return path


def _known(name: str, d: dict, allowed: set) -> dict:
    unknown = set(d) - allowed
    if unknown:
        raise ValueError(f"unknown {name} keys {sorted(unknown)}; expected a subset of {sorted(allowed)}")
    return d


def cell_from_dict(d: dict, robot: str | None = None) -> CellConfig:
    """A :class:`CellConfig` from ``configs/cell/*.yaml``'s dict; ``robot`` overrides its robot."""
    d = dict(_known("cell", d, set(CellConfig.__dataclass_fields__)))
    for key, cls in (("servo", ServoConfig), ("coupling", CouplingConfig), ("sensor", SensorConfig)):
        if key in d:
            d[key] = cls(**_known(f"cell.{key}", dict(d[key]), set(cls.__dataclass_fields__)))
    for key in ("T_B_O", "T_E_A", "T_E_S", "q_seed", "held_damping"):
        if d.get(key) is not None:
            d[key] = tuple(d[key])
    if robot is not None:
        d["robot"] = str(robot)
    return CellConfig(**d)


def controller_from_dict(d: dict, seed: int = 0) -> SkillControllerConfig:
    """A :class:`SkillControllerConfig` from the ``controller:`` dict of ``configs/eval_skill_controller.yaml``."""
    d = dict(_known("controller", d, set(SkillControllerConfig.__dataclass_fields__) - {"seed"}))
    if isinstance(d.get("intensity"), (list, tuple)):
        d["intensity"] = tuple(d["intensity"])
    return SkillControllerConfig(**d, seed=seed)
