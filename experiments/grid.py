"""The paper's experiment grid, run as Ray Tune trials: locally by default, on a cluster with --address.

Grid: bound {slip, const} × symmetry {none, loss+augment, equivariant} × speeds × seeds. Every
trial trains into ``OUT/trials/<name>/``, an ordinary ``symslip train`` folder (so ``symslip eval``
works on it), then evaluates the final policy into ``eval.json``. Re-running the same command
resumes: finished trials are skipped, interrupted or crashed ones continue from their last
checkpoint. Crashed trials are listed at the end, with their error, not silently dropped.
"""
from __future__ import annotations

import argparse
import json
import os
import time
import traceback
from itertools import product
from pathlib import Path

BOUNDS = ("slip", "const")
SYMMETRIES = ("none", "loss+augment", "equivariant")


def trial_name(robot: str, speed: float, bound: str, symmetry: str, seed: int) -> str:
    return f"{robot}_v{speed:g}_{bound}_{symmetry.replace('+', '-')}_s{seed}"


def grid(robot: str, speeds, bounds=BOUNDS, symmetries=SYMMETRIES, seeds=range(5)) -> list[dict]:
    return [dict(robot=robot, speed=float(v), bound=b, symmetry=s, seed=int(k))
            for v, b, s, k in product(speeds, bounds, symmetries, seeds)]


def run_trial(spec: dict) -> dict:
    """Train (or resume) one trial and evaluate it; returns the evaluation metrics."""
    import torch

    from symslip.analysis.evaluate import evaluate
    from symslip.sac import preset_config, train
    from symslip.sac.checkpoint import latest_checkpoint

    torch.set_num_threads(1)
    run_dir = Path(spec["out"]) / "trials" / trial_name(**spec["trial"])
    done = run_dir / "eval.json"
    if done.is_file():
        return json.loads(done.read_text())
    overrides = dict(spec["overrides"])
    config = preset_config(overrides.pop("preset", "default"), **spec["trial"], **overrides)
    resume = latest_checkpoint(run_dir) is not None
    train(config, run_dir, resume=resume, progress=False)
    metrics = evaluate(run_dir, episodes=spec["eval_episodes"])
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(metrics, indent=2))
    os.replace(tmp, done)
    return metrics


def _tune_trainable(config: dict):
    from ray import tune

    spec = config["spec"]
    try:
        tune.report(run_trial(spec))
    except Exception:
        err = Path(spec["out"]) / "trials" / trial_name(**spec["trial"]) / "error.txt"
        err.parent.mkdir(parents=True, exist_ok=True)
        err.write_text(traceback.format_exc())
        raise


def run_grid(trials: list[dict], out: Path, overrides: dict, address: str | None = None, cpus: int | None = None,
             eval_episodes: int = 3, max_failures: int = 1) -> dict:
    """Run all trials through Ray Tune; returns {"completed": [...], "failed": {name: error}}."""
    import ray
    from ray import tune

    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "grid.json").write_text(json.dumps({"trials": trials, "overrides": overrides}, indent=2))
    if address:
        ray.init(address=address, ignore_reinit_error=True)
    else:
        ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, ignore_reinit_error=True,
                 log_to_driver=False)
    specs = [{"trial": t, "overrides": overrides, "out": str(out), "eval_episodes": eval_episodes} for t in trials]
    started = time.time()
    tuner = tune.Tuner(
        tune.with_resources(_tune_trainable, {"cpu": 1}),
        param_space={"spec": tune.grid_search(specs)},
        tune_config=tune.TuneConfig(num_samples=1),
        run_config=tune.RunConfig(name="grid", storage_path=str(out / "ray"), verbose=1,
                                  failure_config=tune.FailureConfig(max_failures=max_failures)),
    )
    results = tuner.fit()
    completed, failed = [], {}
    for res in results:
        name = trial_name(**res.config["spec"]["trial"])
        if res.error is not None:
            failed[name] = str(res.error).splitlines()[-1] if str(res.error) else repr(res.error)
        else:
            completed.append(name)
    summary = {"completed": sorted(completed), "failed": failed, "wall_time_s": time.time() - started}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    ray.shutdown()
    return summary


def main(robot: str, speeds: tuple[float, ...], argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=f"The paper's grid for {robot}: bound × symmetry × speed × seed.")
    ap.add_argument("--out", type=Path, default=Path(f"runs/experiments/{robot}"))
    ap.add_argument("--steps", type=int, default=1_000_000, help="training budget per trial (env steps)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--speeds", type=float, nargs="+", default=list(speeds))
    ap.add_argument("--bounds", nargs="+", default=list(BOUNDS), choices=BOUNDS)
    ap.add_argument("--symmetries", nargs="+", default=list(SYMMETRIES))
    ap.add_argument("--warmup-steps", type=int, default=None)
    ap.add_argument("--preset", default="default", help="configuration every trial starts from: default or paper")
    ap.add_argument("--eval-episodes", type=int, default=3)
    ap.add_argument("--address", default=None, help="address of an existing Ray cluster (default: run locally)")
    ap.add_argument("--cpus", type=int, default=None, help="local CPUs for parallel trials (default: all)")
    args = ap.parse_args(argv)
    overrides = {"total_steps": args.steps, "preset": args.preset}
    if args.warmup_steps is not None:
        overrides["warmup_steps"] = args.warmup_steps
    trials = grid(robot, args.speeds, args.bounds, args.symmetries, range(args.seeds))
    print(f"{len(trials)} trials of {args.steps} steps -> {args.out}")
    summary = run_grid(trials, args.out, overrides, address=args.address, cpus=args.cpus,
                       eval_episodes=args.eval_episodes)
    print(f"completed {len(summary['completed'])}/{len(trials)} trials in {summary['wall_time_s']:.0f} s")
    for name, err in summary["failed"].items():
        print(f"FAILED {name}: {err}  (re-run the same command to resume it)")
    print(f"report: symslip report {args.out}")
    return 1 if summary["failed"] else 0
