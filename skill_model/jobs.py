"""The skill's two jobs as functions of a Hydra config: train on demonstrations, evaluate in closed loop.

``scripts/train_skill.py`` and ``scripts/eval_skill.py`` are thin entry points over :func:`train_job` and
:func:`eval_job` (configs ``configs/train_skill.yaml`` and ``configs/eval_skill.yaml``); a sweep job
(``train_first=true``, ``configs/sweep/``) runs both into one folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.results import write_csv, write_json
from skill_model.checkpoint import load_skill_model
from skill_model.curves import time_to_plateau
from skill_model.evaluation import evaluate, fixed_start, heldout_starts, plot_boxplots, plot_distance
from skill_model.features import n_inputs, parse_features
from skill_model.model import ModelConfig
from skill_model.params import budget_for_k, count_parameters, units_for_budget
from skill_model.plateaus import first_passage, write_distance_curves
from skill_model.policy import SkillPolicy
from skill_model.reuse import adopt, evaluation_settings, find_trained, take_over_evaluation, training_identity
from skill_model.teachers import TeacherPolicy, recorded_people
from skill_model.training import TrainConfig, train
from skill_model.window_policy import WindowedSkillPolicy, resolve_window
from warp_assembly.demos.dataset import DemoDataset, load_demos
from warp_assembly.demos.demonstrator import DemonstratorConfig
from warp_assembly.demos.operators import OperatorFamily
from warp_assembly.tasks.library import make_task
from warp_assembly.viz.rerun_log import record_batch

#: Hydra flags that take a value (the value is not the positional checkpoint)
VALUE_FLAGS = {"--config-name", "-cn", "--config-path", "-cp", "--config-dir", "-cd", "--cfg", "-c", "--package", "-p",
               "--experimental-rerun", "--info", "-i"}


def rewrite_positional(argv: list[str]) -> list[str]:
    """Turn the one positional argument (a checkpoint path) into the override ``checkpoint=PATH``."""
    out, skip = [argv[0]], False
    for a in argv[1:]:
        if skip or a.startswith("-") or "=" in a:
            skip = a in VALUE_FLAGS
            out.append(a)
        else:
            out.append(f"checkpoint={Path(a).resolve()}")
    return out


def select_demos(data: DemoDataset, train_mask: str, valid_mask: str) -> tuple[list, list]:
    """``(train demos, held-out demos)`` of a dataset by filter keys.

    ``train_mask`` is one filter key or a union ``"q0_q1+q1_q2"``; demos of ``valid_mask`` are always
    removed from it, so that the quartile masks (computed over both splits) never leak held-out demos.
    """
    names = [m.strip() for m in train_mask.split("+")]
    for name in [*names, valid_mask]:
        if name not in data.masks:
            raise ValueError(f"no filter key {name!r} in the dataset; it has {sorted(data.masks)}")
    held_out = set(data.masks[valid_mask])
    chosen = set().union(*(data.masks[n] for n in names)) - held_out
    train_demos = [d for k, d in zip(data.keys, data.demos) if k in chosen]
    valid_demos = [d for k, d in zip(data.keys, data.demos) if k in held_out]
    if not train_demos or not valid_demos:
        raise ValueError(f"train mask {train_mask!r} minus {valid_mask!r} leaves {len(train_demos)} demos and "
                         f"{valid_mask!r} has {len(valid_demos)}; both must be non-empty")
    return train_demos, valid_demos


def held_out_demos(model_dirs: list[Path]) -> list:
    """The held-out demonstrations that the sweep models in ``model_dirs`` were trained against.

    Each folder is a sweep job's (its ``.hydra/config.yaml`` names ``dataset`` and ``valid_mask``). Raises when a
    folder is not a job folder, or when the models held out different demos, because their losses would not compare.
    """
    sources = set()
    for model_dir in model_dirs:
        path = Path(model_dir) / ".hydra" / "config.yaml"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: {model_dir} is not a job folder of a Hydra sweep")
        cfg = OmegaConf.load(path)
        sources.add((str(cfg.dataset), str(cfg.valid_mask)))
    if len(sources) != 1:
        raise ValueError(f"the models were trained against different held-out demos {sorted(sources)}; "
                         "their losses do not compare")
    dataset, valid_mask = sources.pop()
    data = load_demos(Path(to_absolute_path(dataset)))
    if valid_mask not in data.masks:
        raise ValueError(f"no filter key {valid_mask!r} in {dataset}; it has {sorted(data.masks)}")
    return [d for k, d in zip(data.keys, data.demos) if k in set(data.masks[valid_mask])]


def training_inputs(cfg: DictConfig) -> tuple[ModelConfig, TrainConfig, Path, list, list]:
    """What a training run of ``cfg`` trains on: ``(model config, train config, dataset path, training demos,
    held-out demos)`` — the model's units from its parameter budget (section 5.1.3) at its own k, or at
    ``skill.units_of_k``'s, the demos by filter key."""
    sk = cfg.skill
    features = parse_features(sk.features)
    sized_k = int(sk.k if sk.get("units_of_k") is None else sk.units_of_k)
    budget = budget_for_k(sized_k, sk.param_budget, {int(k): int(v) for k, v in sk.budget_exceptions.items()})
    units = int(sk.units) if sk.units is not None else units_for_budget(budget, sk.cell, sk.head, sized_k,
                                                                        n_inputs(features))
    model_cfg = ModelConfig(cell=sk.cell, head=sk.head, units=units, k=sk.k, features=features,
                            dropout=sk.dropout, sigma_floor=sk.sigma_floor, stride=sk.stride,
                            start_padding=int(sk.start_padding),
                            wrench_pairing=str(sk.get("wrench_pairing", "same_frame")))
    train_cfg = TrainConfig(**OmegaConf.to_container(cfg.train), seed=int(cfg.seed), device=str(cfg.device))
    dataset = Path(to_absolute_path(cfg.dataset))
    train_demos, valid_demos = select_demos(load_demos(dataset), str(cfg.train_mask), str(cfg.valid_mask))
    return model_cfg, train_cfg, dataset, train_demos, valid_demos


def train_job(cfg: DictConfig, out_dir: Path) -> dict:
    """Train the skill ``cfg.skill`` on ``cfg.dataset`` into ``out_dir`` (resuming); returns results.json's dict.

    Writes checkpoint.pt, curve.csv and curve.png (:func:`skill_model.training.train`). With ``cfg.reuse_trained``
    (a folder) and nothing trained in ``out_dir`` yet, a finished run below that folder with the same
    :func:`skill_model.reuse.training_identity` is copied instead of trained again (``reused_from``: its folder,
    relative to that one).
    """
    torch.set_num_threads(int(cfg.threads))
    model_cfg, train_cfg, dataset, train_demos, valid_demos = training_inputs(cfg)
    identity = training_identity(model_cfg, train_cfg, train_demos, valid_demos, int(cfg.threads))
    reused_from = None
    if cfg.get("reuse_trained") and not (out_dir / "checkpoint.pt").exists():
        root = Path(to_absolute_path(str(cfg.reuse_trained)))
        found = find_trained(root, identity, exclude=out_dir)
        if found is not None:
            folder, record = found
            adopt(folder, out_dir, int(record["iterations"]))
            reused_from = folder.relative_to(root).as_posix()  # the same on every machine (the archive keeps it)
    elif cfg.get("reuse_trained"):
        reused_from = _taken_over_before(out_dir, identity)
    # a taken-over checkpoint is finished: resuming it checks its configs against ours and trains nothing
    result = train(model_cfg, train_demos, valid_demos, train_cfg, out_dir,
                   resume=bool(cfg.resume) or reused_from is not None, progress=bool(cfg.progress))
    curve = result.curve
    trained = [r for r in curve if r["iteration"] > 0]
    plateau_s, plateau_it = time_to_plateau(curve)
    wall = curve[-1]["wall_s"]
    return {
        "dataset": str(dataset),
        "train_mask": str(cfg.train_mask),
        "train_demos": len(train_demos),
        "valid_demos": len(valid_demos),
        "model": model_cfg.to_dict(),
        "parameters": count_parameters(model_cfg.cell, model_cfg.head, model_cfg.n_inputs, model_cfg.units,
                                       model_cfg.k),
        "memory": train_cfg.memory,
        "iterations": int(curve[-1]["iteration"]),
        "final_eval_loss": curve[-1]["eval_loss"],
        "best_eval_loss": min(r["eval_loss"] for r in curve),
        "final_eval_mse": curve[-1]["eval_mse"],
        "loss": "nll" if model_cfg.head == "mdn" else "mse",
        "time_to_plateau_s": plateau_s,
        "plateau_iteration": plateau_it,
        "iterations_per_s": curve[-1]["iteration"] / wall if trained and wall > 0 else None,
        "stopped_early": result.stopped_early,
        "wall_s": wall,
        "checkpoint": str(result.checkpoint),
        "curve_csv": str(result.curve_csv),
        "curve_png": str(result.curve_png),
        "identity": identity,
        "reused_from": reused_from,
    }


def _taken_over_before(out_dir: Path, identity: str) -> str | None:
    """Where the checkpoint in ``out_dir`` was copied from by an earlier run of this job (killed before its
    evaluation finished), as its ``train_results.json`` records for the same training identity; else None."""
    try:
        earlier = json.loads((out_dir / "train_results.json").read_text())
    except (OSError, ValueError):
        return None
    return earlier.get("reused_from") if isinstance(earlier, dict) and earlier.get("identity") == identity else None


def _starts(task, kind: str, n: int, seed: int) -> torch.Tensor:
    if kind == "fixed":
        return fixed_start(task).expand(n, 7).clone()
    if kind == "mixed":
        return heldout_starts(task, n, seed)
    raise ValueError(f"eval.starts must be 'mixed' or 'fixed', got {kind!r}")


def _recorded_people(cfg: DictConfig):
    """``cfg.teachers.experience_from``'s training demos' (person, experience) pairs, or None."""
    path = cfg.teachers.get("experience_from")
    return None if path is None else recorded_people(to_absolute_path(str(path)))


def _rollouts(cfg: DictConfig, model, task, starts: torch.Tensor, strength: float, record_worlds: int,
              recorded=None, window: int | None = None):
    """One closed-loop evaluation from ``starts``: of ``model`` at output ``strength`` (cfg.eval's other
    settings; ``window``: run on windows of that many predictions, :func:`_window`), or of the teachers when
    ``model`` is None (``policy=teachers``; ``recorded``: their people's (person, experience) pairs,
    :func:`_recorded_people`)."""
    ev = cfg.eval
    batch = min(int(ev.batch), len(starts))
    if model is None:
        policy = TeacherPolicy(task, batch, OperatorFamily(**OmegaConf.to_container(cfg.operator)),
                               num_operators=int(cfg.teachers.num_operators),
                               session_trials=int(cfg.teachers.session_trials), seed=int(cfg.teachers.seed),
                               demonstrator=DemonstratorConfig(frame_dt=task.sim_params.frame_dt), device=str(cfg.device),
                               recorded=recorded)
    else:
        hold = int(ev.hold) if ev.hold is not None else int(model.config.stride)
        kwargs = dict(mode=str(ev.mode), hold=hold, strength=strength, noise_scale=float(ev.noise_scale),
                      seed=int(cfg.seed), device=str(cfg.device))
        policy = (SkillPolicy(model, num_worlds=batch, **kwargs) if window is None
                  else WindowedSkillPolicy(model, batch, window, **kwargs))
    result = evaluate(policy, task, starts, tuple(float(t) for t in ev.time_limits), device=str(cfg.device),
                      record_worlds=record_worlds, progress=bool(cfg.progress), clip_wrench=bool(ev.clip_wrench))
    return policy, result


def _window(cfg: DictConfig, checkpoint: Path | None) -> int | None:
    """``cfg.eval.window`` as a number of predictions (:func:`skill_model.window_policy.resolve_window`)."""
    return resolve_window(cfg.eval.get("window"), checkpoint, "eval.window")


def _write_rollouts(result, path: Path) -> None:
    rows = result.rows()
    write_csv(path, list(rows[0]), [list(r.values()) for r in rows])


def eval_job(cfg: DictConfig, out_dir: Path) -> dict:
    """Evaluate ``cfg.checkpoint`` (or train it first, ``cfg.train_first``) in closed loop; returns results.json's dict.

    Writes rollouts.csv, boxplot.png, distance.png, rollouts.rrd and with ``cfg.eval.curves`` distance_curve.csv
    (:func:`skill_model.plateaus.write_distance_curves`; results.json then also holds the median first-passage
    times, :func:`skill_model.plateaus.first_passage`) into ``out_dir``. Each entry of
    ``cfg.eval.variants`` (``{name, starts, rollouts, strength}``, any but ``name`` optional) evaluates the
    same model once more, e.g. from the thesis' fixed start or at strength 1.0: rollouts_<name>.csv and
    ``results["variants"][name]``. ``results["evaluation"]`` records the settings the rollouts depend on
    (:func:`skill_model.reuse.evaluation_settings`); a model copied from another sweep (``reuse_trained``) that was
    evaluated there under the same settings has that evaluation copied (``evaluation_reused_from``), not run again.
    """
    torch.set_num_threads(int(cfg.threads))
    policy_kind = str(cfg.get("policy", "skill"))
    if policy_kind not in ("skill", "teachers"):
        raise ValueError(f"policy must be 'skill' or 'teachers', got {policy_kind!r}")
    train_results = None
    model = checkpoint = None
    if policy_kind == "teachers":
        if cfg.train_first:
            raise ValueError("policy=teachers evaluates the demonstrators: there is nothing to train (train_first=false)")
    elif cfg.train_first:
        train_results = train_job(cfg, out_dir)
        # not results.json: that marks an evaluated model (a sweep killed in evaluation must evaluate it again)
        write_json(out_dir / "train_results.json", train_results)
        checkpoint = Path(train_results["checkpoint"])
    else:
        checkpoint = Path(to_absolute_path(str(cfg.checkpoint)))
    settings = evaluation_settings(cfg)
    if train_results is not None and train_results["reused_from"] is not None:
        # the model another sweep evaluated already under the same settings: its rollouts, bit for bit
        src = Path(to_absolute_path(str(cfg.reuse_trained))) / train_results["reused_from"]
        taken = take_over_evaluation(src, out_dir, settings, train_results["identity"])
        if taken is not None:
            return {**taken, "checkpoint": str(checkpoint), "train": train_results,
                    "evaluation_reused_from": train_results["reused_from"]}
    if checkpoint is not None:
        if not checkpoint.is_file():
            raise FileNotFoundError(f"checkpoint {checkpoint} does not exist (pass the checkpoint.pt of a train_skill run)")
        model = load_skill_model(checkpoint, str(cfg.device))
    task = make_task(cfg.task.name, **OmegaConf.to_container(cfg.task.kwargs))
    ev = cfg.eval
    starts = _starts(task, str(ev.starts), int(ev.rollouts), int(cfg.seed))
    recorded = _recorded_people(cfg) if model is None else None  # read the dataset once for every evaluation
    window = _window(cfg, checkpoint) if model is not None else None
    policy, result = _rollouts(cfg, model, task, starts, float(ev.strength), int(ev.record_worlds), recorded, window)
    limit = max(result.limits)
    summaries = {f"{lim:g}s": result.summary(lim) for lim in result.limits}
    _write_rollouts(result, out_dir / "rollouts.csv")
    plot_boxplots({cfg.task.name: result}, limit, str(out_dir / "boxplot.png"))
    plot_distance(result, out_dir / "distance.png")
    curves_csv = passage = None
    if ev.get("curves", False):
        curves_csv = str(write_distance_curves(out_dir / "distance_curve.csv", result.distance_curve, result.curve_dt))
        passage = first_passage(result.distance_curve, result.curve_dt)
    variants = {}
    for v in ev.get("variants") or []:
        v_starts = _starts(task, str(v.get("starts", ev.starts)), int(v.get("rollouts", ev.rollouts)), int(cfg.seed))
        v_strength = float(v.get("strength", ev.strength))
        _, v_result = _rollouts(cfg, model, task, v_starts, v_strength, 0, recorded, window)
        _write_rollouts(v_result, out_dir / f"rollouts_{v.name}.csv")
        variants[str(v.name)] = {"starts": str(v.get("starts", ev.starts)), "rollouts": v_result.rollouts,
                                 "strength": v_strength, "wall_s": v_result.wall_s,
                                 "rollouts_csv": str(out_dir / f"rollouts_{v.name}.csv"),
                                 "limits": {f"{lim:g}s": v_result.summary(lim) for lim in v_result.limits},
                                 "wrench": v_result.wrench.summary()}
    rrd = None
    if result.trajectory.shape[1] > 0:
        rrd = record_batch(str(out_dir / "rollouts.rrd"), task, result.trajectory, result.frame_dt)
    top = summaries[f"{limit:g}s"]
    results = {
        "task": cfg.task.name,
        "rollouts": result.rollouts,
        "success_rate": top["success_rate"],
        "median_time_s": top["median_time_s"],
        "wall_s": result.wall_s,
        "rollouts_per_s": result.rollouts / result.wall_s,
        "simulated_s_per_wall_s": result.rollouts * limit / result.wall_s,
        "starts": str(ev.starts),
        "policy": policy_kind,
        "checkpoint": None if checkpoint is None else str(checkpoint),
        "operator": OmegaConf.to_container(cfg.operator) if model is None else None,
        "mode": str(ev.mode) if model is not None else None,
        "hold": getattr(policy, "hold", None),
        "window": window,
        "strength": float(ev.strength) if model is not None else None,
        "limits": summaries,
        "wrench": result.wrench.summary(),
        "variants": variants,
        "train": train_results,
        "evaluation": settings,
        "evaluation_reused_from": None,
        "rollouts_csv": str(out_dir / "rollouts.csv"),
        "boxplot_png": str(out_dir / "boxplot.png"),
        "distance_png": str(out_dir / "distance.png"),
        "distance_curve_csv": curves_csv,
        "first_passage": passage,
        "rrd": rrd,
    }
    return results
