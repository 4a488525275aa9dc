"""Ship a trained skill: weights and standardisation only (no optimiser or RNG state), plus a sidecar JSON.

    python scripts/export_skill.py outputs/train_skill/<time>/checkpoint.pt --task toy_brick \\
        --out skill_controller/assets/toy_brick_skill.pt --record-cmd "..." --train-cmd "..." \\
        --free-eval outputs/eval_skill/.../results.json --arm-eval outputs/eval_skill_controller/.../results.json

The sidecar (``<out>.json``) records the task, the exact commands, the seed, the file's SHA-256, the model
configuration and the checkpoint's own evaluations (free part and arm), so a reader can reproduce it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import sys
from pathlib import Path

from assembly_common.atomic_io import atomic_write_text
from skill_model.checkpoint import load_skill_model, model_payload, save_checkpoint

EVAL_KEYS = ("trials", "rollouts", "success_rate", "median_time_s", "free_part_success_rate", "time_limit_s",
             "limits", "robot", "skill_rate_hz", "control_rate_hz", "wall_s", "arm_cycles_per_s", "controller",
             "mode", "hold")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--task", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--record-cmd", required=True)
    ap.add_argument("--train-cmd", required=True)
    ap.add_argument("--free-eval", type=Path, action="append", default=[], help="eval_skill.py results.json")
    ap.add_argument("--arm-eval", type=Path, action="append", default=[], help="eval_skill_controller.py results.json")
    args = ap.parse_args()
    model = load_skill_model(args.checkpoint)
    save_checkpoint(args.out, model_payload(model))
    sha = hashlib.sha256(args.out.read_bytes()).hexdigest()

    def evals(paths):
        out = []
        for p in paths:
            r = json.loads(p.read_text())
            out.append({k: r[k] for k in EVAL_KEYS if k in r})
        return out

    free, arm = evals(args.free_eval), evals(args.arm_eval)
    side = {
        "task": args.task,
        "file": args.out.name,
        "bytes": args.out.stat().st_size,
        "sha256": sha,
        "seed": args.seed,
        "parameters": sum(p.numel() for p in model.parameters()),
        "model_config": model.config.to_dict(),
        "commands": {"record": args.record_cmd, "train": args.train_cmd,
                     "export": " ".join(["python", "scripts/export_skill.py"] + [shlex.quote(a) for a in sys.argv[1:]])},
        "evaluation": {"free_part": free[0] if free else None, "arm": arm[0] if arm else None,
                       "all_free_part": free, "all_arm": arm},
    }
    atomic_write_text(args.out.with_suffix(".json"), json.dumps(side, indent=2))
    print(json.dumps({"out": str(args.out), "bytes": side["bytes"], "sha256": sha}))


if __name__ == "__main__":
    main()
