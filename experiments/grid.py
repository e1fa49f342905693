"""The paper's experiment grid, run as Ray Tune trials: locally by default, on a cluster with --address.

Grid: bound {slip, const} × symmetry {none, loss+augment, equivariant} × speeds × seeds. With
``--seeds-per-trial K`` a Ray trial (one CPU) trains K seeds of one configuration in one process with
one batched update; each seed still has its own trial folder. Every
trial trains into ``OUT/trials/<name>/``, an ordinary ``symslip train`` folder (so ``symslip eval``
works on it), until its env-step cap (``--steps``), its training wall-clock budget (``--budget-s``)
or a periodic deterministic evaluation of mean length ``--stop-eval-length``, whichever comes
first; ``trial.json`` records which (``ended``: steps / budget / reached) and where it ran, then the
final policy is evaluated into ``eval.json``. Re-running the same command resumes: finished trials
(``eval.json``) are read without starting Ray, trained ones only evaluated, interrupted or crashed
ones continue from their last checkpoint with the training time already spent counted against the
budget (the time of the steps after that checkpoint, which are trained again, is not counted twice).
Crashed trials are listed at the end, with their error, not silently dropped.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import socket
import sys
import time
import traceback
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from symslip.sac import SACConfig

BOUNDS = ("slip", "const")
SYMMETRIES = ("none", "loss+augment", "equivariant")
TRIAL_RECORD = "trial.json"
LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's multi-node switch; "0" makes a local instance take 127.0.0.1 as its node IP and so bind its
servers to loopback only (see :func:`ray_session`)."""


class ClusterError(RuntimeError):
    """No connection to the Ray cluster at --address (one line: why, what to set)."""


def trial_name(robot: str, speed: float, bound: str, symmetry: str, seed: int) -> str:
    return f"{robot}_v{speed:g}_{bound}_{symmetry.replace('+', '-')}_s{seed}"


def grid(robot: str, speeds, bounds=BOUNDS, symmetries=SYMMETRIES, seeds=range(5)) -> list[dict]:
    return [dict(robot=robot, speed=float(v), bound=b, symmetry=s, seed=int(k))
            for v, b, s, k in product(speeds, bounds, symmetries, seeds)]


def trial_config(spec: dict) -> SACConfig:
    """The SACConfig of a trial spec: its preset with the trial's fields and the grid's overrides; one
    torch thread (a trial holds one CPU of the grid) unless the overrides say otherwise."""
    from symslip.sac import preset_config

    overrides = {"threads": 1, **spec["overrides"]}
    return preset_config(overrides.pop("preset", "default"), **spec["trial"], **overrides)


def _write_json(path: Path, data: dict) -> None:
    from symslip.sac.checkpoint import atomic_write

    atomic_write(path, lambda f: f.write((json.dumps(data, indent=2) + "\n").encode()))


def record_trial(trainer, resumed_from: int | None, node_id: str | None, **extra) -> None:
    """``trial.json`` of a trained trial: how it ended, its training, its evaluations and where it ran."""
    from symslip.analysis.curves import eval_rows

    config, evals = trainer.config, eval_rows(trainer.run_dir)["length"].tolist()
    _write_json(trainer.run_dir / TRIAL_RECORD, {
        "ended": trainer.stop_reason, "step": trainer.step, "elapsed_s": trainer.elapsed,
        "total_steps": config.total_steps, "time_limit_s": config.time_limit_s,
        "stop_eval_length": config.stop_eval_length, "last_eval_length": evals[-1] if evals else None,
        "best_eval_length": max(evals, default=None), "resumed_from_step": resumed_from, **extra,
        "node_id": node_id, "hostname": socket.gethostname(), "pid": os.getpid()})


def run_trial(spec: dict, node_id: str | None = None) -> dict:
    """Train (or resume) one trial, record how it ended in ``trial.json``, evaluate it into
    ``eval.json``; returns the evaluation metrics. ``node_id``: the Ray node it runs on (recorded)."""
    import torch

    from symslip.analysis.evaluate import evaluate
    from symslip.sac.checkpoint import latest_checkpoint
    from symslip.sac.trainer import Trainer

    torch.set_num_threads(1)
    run_dir = Path(spec["out"]) / "trials" / trial_name(**spec["trial"])
    done = run_dir / "eval.json"
    if done.is_file():
        return json.loads(done.read_text())
    if not (run_dir / TRIAL_RECORD).is_file():  # not trained to its end yet
        config = trial_config(spec)
        resume = latest_checkpoint(run_dir) is not None
        trainer = Trainer(config, run_dir, resume=resume)
        start = trainer.step
        trainer.run(progress=False)
        record_trial(trainer, start if resume else None, node_id)
    metrics = evaluate(run_dir, episodes=spec["eval_episodes"])
    _write_json(done, metrics)
    (run_dir / "error.txt").unlink(missing_ok=True)  # a crash before this resume, now run past
    return metrics


def _finished(spec: dict) -> bool:
    """Whether a trial is trained, recorded and evaluated (a re-run only reads it)."""
    run_dir = Path(spec["out"]) / "trials" / trial_name(**spec["trial"])
    return (run_dir / "eval.json").is_file() and (run_dir / TRIAL_RECORD).is_file()


def run_trials_batched(specs: list[dict], node_id: str | None = None) -> dict:
    """Train the trials ``specs`` (one configuration, seeds apart) in one process with one batched
    update (:class:`symslip.sac.seed_batch.SeedBatch`), each into its own trial folder, then record
    and evaluate each as :func:`run_trial` does; returns {trial name: evaluation metrics}."""
    import torch

    from symslip.sac.checkpoint import latest_checkpoint
    from symslip.sac.seed_batch import SeedBatch

    torch.set_num_threads(1)
    dirs = [Path(spec["out"]) / "trials" / trial_name(**spec["trial"]) for spec in specs]
    todo = [k for k, d in enumerate(dirs) if not (d / TRIAL_RECORD).is_file()]
    if todo:
        starts = {k: latest_checkpoint(dirs[k]) for k in todo}
        batch = SeedBatch([trial_config(specs[k]) for k in todo], [dirs[k] for k in todo], resume=True)
        first = [t.step for t in batch.trainers]
        batch.run(progress=False)
        for k, trainer, start in zip(todo, batch.trainers, first):
            if trainer.stop_reason == "diverged":
                raise RuntimeError(f"{dirs[k].name} diverged at step {trainer.step} (non-finite loss)")
            record_trial(trainer, start if starts[k] is not None else None, node_id, seeds_in_process=len(todo))
    return {d.name: run_trial(spec, node_id) for d, spec in zip(dirs, specs)}  # each trained: evaluated only


def _tune_trainable(config: dict):
    import ray
    from ray import tune

    specs = config["spec"] if isinstance(config["spec"], list) else [config["spec"]]
    node = ray.get_runtime_context().get_node_id()
    try:
        if len(specs) == 1:
            tune.report(run_trial(specs[0], node_id=node))
        else:
            tune.report({"trials": run_trials_batched(specs, node_id=node)})
    except Exception:
        for spec in specs:
            err = Path(spec["out"]) / "trials" / trial_name(**spec["trial"]) / "error.txt"
            err.parent.mkdir(parents=True, exist_ok=True)
            err.write_text(traceback.format_exc())
        raise


def batched(specs: list[dict], seeds_per_trial: int) -> list[dict | list[dict]]:
    """The Ray trials of ``specs``: one spec each, or with ``seeds_per_trial`` > 1 lists of up to that
    many specs that differ only in their seed (one process each, one batched update)."""
    if seeds_per_trial <= 1:
        return specs
    groups: dict[tuple, list[dict]] = {}
    for spec in specs:
        key = tuple(sorted((k, v) for k, v in spec["trial"].items() if k != "seed"))
        groups.setdefault(key, []).append(spec)
    return [group[i:i + seeds_per_trial] for group in groups.values() for i in range(0, len(group), seeds_per_trial)]


@contextmanager
def ray_session(address: str | None = None, cpus: int | None = None) -> Iterator[None]:
    """Connect to the Ray cluster at ``address``, or start a local instance of ``cpus`` CPUs that
    listens on loopback only; shut down on exit.

    Ray (2.60) binds its gRPC servers to 127.0.0.1 only when its node IP is 127.0.0.1, and maps a
    requested 127.0.0.1 to the host's routable IP unless multi-node clusters are switched off
    (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, which Ray reads into ``ray_constants.ENABLE_RAY_CLUSTER``
    when imported): both are switched off for the local instance's lifetime and restored afterwards.
    """
    import ray
    from ray._private import ray_constants

    if address:
        try:
            ray.init(address=address)
        except ConnectionError as exc:
            if "InvalidAuthToken" in str(exc.__cause__):  # Ray gives its auth error as text in the cause
                raise ClusterError(f"the Ray cluster at {address} refused this driver's token: set "
                                   f"RAY_AUTH_MODE=token and the cluster's token (RAY_AUTH_TOKEN, "
                                   f"RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token)") from exc
            raise ClusterError(f"could not connect to a Ray cluster at {address} ({exc}); "
                               f"is `ray start --head` running there?") from exc
        try:
            yield
        finally:
            ray.shutdown()
        return
    saved_env, saved_flag = os.environ.get(LOOPBACK_ENV), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[LOOPBACK_ENV], ray_constants.ENABLE_RAY_CLUSTER = "0", False  # the env: for Ray's processes
    try:
        ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False)
        yield
    finally:
        ray.shutdown()
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(LOOPBACK_ENV, None)
        else:
            os.environ[LOOPBACK_ENV] = saved_env


def run_grid(trials: list[dict], out: Path, overrides: dict, address: str | None = None, cpus: int | None = None,
             eval_episodes: int = 3, max_failures: int = 1, command: str | None = None,
             seeds_per_trial: int = 1) -> dict:
    """Run all trials through Ray Tune; returns {"completed": [...], "failed": {name: error},
    "ended": {name: steps|budget|reached}, "wall_time_s": ...}. ``command`` (the command line) is
    appended to OUT/grid.json's ``commands``, and its trials to the ``trials`` listed there. A bad
    override raises ValueError before Ray starts. ``seeds_per_trial`` > 1: each Ray trial (one CPU)
    trains that many seeds of one configuration in one process (:func:`run_trials_batched`)."""
    out = Path(out).resolve()
    specs = [{"trial": t, "overrides": overrides, "out": str(out), "eval_episodes": eval_episodes} for t in trials]
    for spec in specs:
        trial_config(spec)
    from ray import tune

    record_command(out, command, trials, overrides)
    started = time.time()
    outcomes, todo = [], []  # finished groups are only read: no Ray trial
    for group in batched(specs, seeds_per_trial):
        if all(_finished(s) for s in (group if isinstance(group, list) else [group])):
            outcomes.append((group, None))
        else:
            todo.append(group)
    if todo:
        with ray_session(address, cpus):
            tuner = tune.Tuner(
                tune.with_resources(_tune_trainable, {"cpu": 1}),
                param_space={"spec": tune.grid_search(todo)},
                tune_config=tune.TuneConfig(num_samples=1),
                run_config=tune.RunConfig(name="grid", storage_path=str(out / "ray"), verbose=1,
                                          failure_config=tune.FailureConfig(max_failures=max_failures)),
            )
            outcomes += paired_outcomes(todo, tuner.fit())
    completed, failed, ended = [], {}, {}
    for group, error in outcomes:
        for spec in group if isinstance(group, list) else [group]:
            name = trial_name(**spec["trial"])
            if error is not None:
                failed[name] = str(error).splitlines()[-1] if str(error) else repr(error)
            else:
                completed.append(name)
                ended[name] = json.loads((out / "trials" / name / TRIAL_RECORD).read_text())["ended"]
    summary = {"completed": sorted(completed), "failed": failed, "ended": dict(sorted(ended.items())),
               "wall_time_s": time.time() - started}
    with _locked(out):
        _write_json(out / "summary.json", _merged(out / "summary.json", summary))
    return summary


def paired_outcomes(todo: list, results) -> list[tuple]:
    """(group, error) for each group of ``todo`` from Tune's ``results``: a result whose trial failed
    before it started carries no config, so a group that no result names gets the error of those
    (or says that it reported nothing)."""
    outcomes, unnamed = [], []
    for res in results:
        spec = (res.config or {}).get("spec")
        if spec is None:
            unnamed.append(res.error)
        else:
            outcomes.append((spec, res.error))
    named = [group for group, _ in outcomes]
    lost = next((e for e in unnamed if e is not None), None) or RuntimeError("its Ray trial reported no result")
    return outcomes + [(group, lost) for group in todo if group not in named]


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold OUT's lock: commands sharing one OUT read, merge and write its JSON files one at a time."""
    import fcntl

    with open(out / ".grid.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def record_command(out: Path, command: str | None, trials: list[dict], overrides: dict) -> None:
    """Append ``command`` (with its folder and start time) and its new ``trials`` to OUT/grid.json."""
    out.mkdir(parents=True, exist_ok=True)
    record = out / "grid.json"
    with _locked(out):
        old = json.loads(record.read_text()) if record.is_file() else {}
        commands = old.get("commands", []) + [{"command": command, "cwd": os.getcwd(),
                                               "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}]
        listed = old.get("trials", []) + [t for t in trials if t not in old.get("trials", [])]
        _write_json(record, {"commands": commands, "trials": listed, "overrides": overrides})


def _merged(path: Path, summary: dict) -> dict:
    """OUT/summary.json with this command's trials added: the grid's other parts (run by other
    commands into the same OUT, such as other seeds) stay listed; a trial's latest outcome wins."""
    old = json.loads(path.read_text()) if path.is_file() else {}
    mine = set(summary["completed"]) | set(summary["failed"])
    completed = sorted(set(summary["completed"]) | (set(old.get("completed", [])) - mine))
    failed = {**{k: v for k, v in old.get("failed", {}).items() if k not in mine}, **summary["failed"]}
    ended = {**{k: v for k, v in old.get("ended", {}).items() if k not in mine}, **summary["ended"]}
    return {"completed": completed, "failed": dict(sorted(failed.items())), "ended": dict(sorted(ended.items())),
            "wall_time_s": summary["wall_time_s"]}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        """One line, no usage block."""
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(kind: type, low: float, strict: bool):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
        if not math.isfinite(value) or value < low or (strict and value == low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low:g}, got {text}")
        return value
    return parse


def main(robot: str, speeds: tuple[float, ...], argv: list[str] | None = None) -> int:
    ap = _Parser(description=f"The paper's grid for {robot}: bound × symmetry × speed × seed.")
    ap.add_argument("--out", type=Path, default=Path(f"runs/experiments/{robot}"))
    ap.add_argument("--steps", type=_number(int, 0, True), default=1_000_000,
                    help="env-step cap per trial (default 1e6)")
    ap.add_argument("--budget-s", type=_number(float, 0, True), default=None,
                    help="training wall-clock per trial, in seconds (default: none); an interrupted trial "
                         "resumes with the time it had spent counted")
    ap.add_argument("--stop-eval-length", type=_number(int, 0, False), default=1000,
                    help="stop a trial at a periodic deterministic evaluation of this mean episode length "
                         "(default 1000; 0: never)")
    ap.add_argument("--eval-interval", type=_number(int, 0, False), default=5000,
                    help="env steps between those evaluations (default 5000; 0: none)")
    ap.add_argument("--seeds", type=_number(int, 0, True), default=5, help="how many seeds (default 5)")
    ap.add_argument("--first-seed", type=_number(int, 0, False), default=0,
                    help="seeds --first-seed … --first-seed + --seeds − 1 (default 0)")
    ap.add_argument("--speeds", type=float, nargs="+", default=list(speeds))
    ap.add_argument("--bounds", nargs="+", default=list(BOUNDS), choices=BOUNDS)
    ap.add_argument("--symmetries", nargs="+", default=list(SYMMETRIES))
    ap.add_argument("--warmup-steps", type=_number(int, 0, False), default=None)
    ap.add_argument("--preset", default="default",
                    help="preset every trial starts from: paper, default, default-batch256 (the committed grids' "
                         "configuration) or default-no-gait-levers")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a config field every trial changes on top of --preset (repeatable; JSON values)")
    ap.add_argument("--eval-episodes", type=_number(int, 0, True), default=3,
                    help="episodes of each trial's final evaluation (eval.json)")
    ap.add_argument("--address", default=None,
                    help="HOST:PORT of a running Ray cluster (default: a local instance on loopback); "
                         "with the cluster's token, RAY_AUTH_MODE=token")
    ap.add_argument("--cpus", type=_number(int, 0, True), default=None,
                    help="local CPUs for parallel trials (default: all)")
    ap.add_argument("--seeds-per-trial", type=_number(int, 0, True), default=1,
                    help="seeds of one configuration trained in one process (one Ray trial, one CPU) with one "
                         "batched update (default 1: a process per seed)")
    args = ap.parse_args(argv)
    if args.stop_eval_length and not args.eval_interval:
        ap.error(f"--stop-eval-length {args.stop_eval_length} needs evaluations: give --eval-interval > 0 "
                 f"(or --stop-eval-length 0)")
    overrides = {"total_steps": args.steps, "preset": args.preset, "time_limit_s": args.budget_s or 0.0,
                 "stop_eval_length": args.stop_eval_length, "eval_interval": args.eval_interval}
    if args.warmup_steps is not None:
        overrides["warmup_steps"] = args.warmup_steps
    from symslip.cli import parse_set

    try:
        overrides.update(parse_set(args.set))
    except ValueError as exc:
        ap.error(str(exc))
    trials = grid(robot, args.speeds, args.bounds, args.symmetries, range(args.first_seed, args.first_seed + args.seeds))
    budget = f", at most {args.budget_s:g} s of training" if args.budget_s else ""
    stop = f", stop at evaluation length {args.stop_eval_length}" if args.stop_eval_length else ""
    print(f"{len(trials)} trials of at most {args.steps} steps{budget}{stop} -> {args.out}")
    command = shlex.join([sys.argv[0], *(sys.argv[1:] if argv is None else argv)])
    try:
        summary = run_grid(trials, args.out, overrides, address=args.address, cpus=args.cpus,
                           eval_episodes=args.eval_episodes, command=command, seeds_per_trial=args.seeds_per_trial)
    except (ValueError, ClusterError) as exc:
        ap.error(str(exc).splitlines()[0])
    ended = Counter(summary["ended"].values())
    print(f"completed {len(summary['completed'])}/{len(trials)} trials in {summary['wall_time_s']:.0f} s "
          f"(ended: {', '.join(f'{why} {n}' for why, n in sorted(ended.items())) or 'none'})")
    for name, err in summary["failed"].items():
        print(f"FAILED {name}: {err}  (re-run the same command to resume it)")
    print(f"report: symslip report {args.out}")
    return 1 if summary["failed"] else 0
