"""Is resume bit-exact over a long run? Train a preset straight for ``--steps`` env steps; train it
again, killed at ``--kill-at`` and resumed from its last checkpoint; compare the final weights, the
metrics.csv and every periodic evaluation.

    .venv/bin/python experiments/resume_check.py --robot bolt --steps 30000 --kill-at 8000 --out runs/resume_check

The tests check the same at a few hundred steps; this runs the preset at full size (networks,
batch, buffer) for as long as you give it.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import torch

from symslip.sac import preset_config, train
from symslip.sac.checkpoint import latest_checkpoint, load_checkpoint


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="bolt")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--kill-at", type=int, default=8_000)
    ap.add_argument("--checkpoint-interval", type=int, default=4_000)
    ap.add_argument("--eval-interval", type=int, default=2_000)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    if not 0 < args.kill_at < args.steps:
        ap.error(f"--kill-at must lie between 0 and --steps ({args.steps}), got {args.kill_at}")
    if (args.out / "straight").exists() or (args.out / "killed").exists():
        ap.error(f"{args.out} already holds a check; give a new --out")

    def config():
        return preset_config(args.preset, robot=args.robot, total_steps=args.steps, warmup_steps=1000,
                             checkpoint_interval=args.checkpoint_interval, eval_interval=args.eval_interval,
                             seed=args.seed)

    straight = train(config(), args.out / "straight")

    def kill(step: int) -> None:  # steps advance by n_envs: kill at the first one past --kill-at
        if step >= args.kill_at:
            raise KeyboardInterrupt
    try:
        train(config(), args.out / "killed", callback=kill)
        raise SystemExit(f"resume_check: the run was never killed (no step reached --kill-at {args.kill_at})")
    except KeyboardInterrupt:
        pass
    resumed_from = load_checkpoint(latest_checkpoint(args.out / "killed"))["step"]
    resumed = train(config(), args.out / "killed", resume=True)
    a, b = straight.agent.state_dict(), resumed.agent.state_dict()
    differing = [k for k in a if not torch.equal(a[k], b[k])]
    evals = [[(row["step"], row["length"]) for row in csv.DictReader(open(args.out / run / "eval.csv"))]
             for run in ("straight", "killed")]
    result = {"preset": args.preset, "robot": args.robot, "steps": args.steps, "killed_at": args.kill_at,
              "resumed_from": resumed_from,
              "differing_tensors": differing, "weights_equal": not differing,
              "metrics_equal": (args.out / "straight" / "metrics.csv").read_text()
              == (args.out / "killed" / "metrics.csv").read_text(),
              "evaluations_equal": evals[0] == evals[1], "evaluations": len(evals[0])}
    (args.out / "resume_check.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0 if result["weights_equal"] and result["metrics_equal"] and result["evaluations_equal"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
