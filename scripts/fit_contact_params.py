"""Fit a contact parameter (default: friction mu) to a recorded trajectory through wp.Tape (issue 2).

    python scripts/fit_contact_params.py                       # mu: 0.8 -> fitted, truth 0.5
    python scripts/fit_contact_params.py parameter=k_p true_value=1e5 initial=3e5

Records a reference with the fused AssemblySim at ``true_value``, fits from ``initial`` with Adam on the
tape gradients, and writes results.json and fit_contact_params.png to the Hydra run folder.
"""

import json
from dataclasses import replace
from pathlib import Path

import hydra
import matplotlib
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from assembly_common.atomic_io import atomic_write  # noqa: E402
from assembly_common.warp_runtime import init_warp  # noqa: E402
from warp_assembly.sim.differentiable import DiffSim  # noqa: E402
from warp_assembly.sim.fit_contact import fit_contact_parameter, record_reference, sliding_case  # noqa: E402
from warp_assembly.tasks.library import make_task  # noqa: E402


@hydra.main(config_path="../configs", config_name="fit_contact_params", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out = Path(HydraConfig.get().runtime.output_dir)
    task = make_task("peg_in_hole", **cfg.task_kwargs)
    g = torch.Generator().manual_seed(int(cfg.seed))
    c = cfg.case
    starts, f_h = sliding_case(task, int(c.worlds), int(c.frames), g, press=float(c.press), push=float(c.push),
                               radius=float(c.radius))
    truth = replace(task.sim_params, **{cfg.parameter: float(cfg.true_value)})
    x_ref = record_reference(task, truth, starts, f_h, device=cfg.device)
    sim = DiffSim(task, task.sim_params, device=cfg.device)
    res = fit_contact_parameter(sim, starts, f_h, x_ref, name=cfg.parameter, initial=float(cfg.initial),
                                iterations=int(cfg.fit.iterations), lr=float(cfg.fit.lr),
                                lr_decay=float(cfg.fit.lr_decay), rot_weight=float(cfg.fit.rot_weight), progress=True)
    results = {
        "parameter": res.name, "true": float(cfg.true_value), "initial": res.initial, "fitted": res.fitted,
        "relative_error": abs(res.fitted - float(cfg.true_value)) / abs(float(cfg.true_value)),
        "worlds": int(c.worlds), "frames": int(c.frames),
        "loss_m2": res.losses, "values": res.values, "grads": res.grads,
    }  # fmt: skip
    atomic_write(out / "results.json", lambda p: Path(p).write_text(json.dumps(results, indent=2)))

    fig, (ax_l, ax_v) = plt.subplots(1, 2, figsize=(10, 4))
    ax_l.semilogy(res.losses)
    ax_l.set_xlabel("iteration")
    ax_l.set_ylabel("trajectory loss [m$^2$]")
    ax_v.plot(res.values, label="iterate")
    ax_v.axhline(float(cfg.true_value), color="k", ls="--", label="true")
    ax_v.set_xlabel("iteration")
    ax_v.set_ylabel(res.name)
    ax_v.legend()
    fig.suptitle(f"fit of {res.name}: {res.initial:g} -> {res.fitted:.4g} (true {float(cfg.true_value):g})")
    fig.tight_layout()
    atomic_write(out / "fit_contact_params.png", lambda p: fig.savefig(p, dpi=120, format="png"))
    plt.close(fig)
    print(json.dumps({k: results[k] for k in ("parameter", "true", "initial", "fitted", "relative_error")}))


if __name__ == "__main__":
    main()
