"""Copy a grid's results, light, into experiments/results/NAME/: what the report and evaluation need.

    python experiments/collect_results.py runs/experiments/bolt bolt_budget
    python experiments/collect_results.py runs/more_seeds bolt_budget --add   # into the existing copy

Kept: the grid's ``grid.json``, ``summary.json`` and ``report/`` (if made); per finished or failed
trial ``config.json``, ``metrics.csv``, ``eval.csv``, ``eval.json``, ``trial.json``, ``error.txt``,
``provenance.json`` and ``policy.pt``, plus ``best_policy.pt`` where its weights differ from ``policy.pt``'s (at half
precision where that copy loads, else as is). Left out: checkpoints (each holds the whole replay
buffer), TensorBoard events, Ray Tune's own folder. Unfinished trials (no ``eval.json``, no
``error.txt``) are not collected.
"""
from __future__ import annotations

import argparse
import filecmp
import json
import shutil
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grid import _merged, _write_json  # noqa: E402

TRIAL_FILES = ("config.json", "metrics.csv", "eval.csv", "eval.json", "trial.json", "error.txt", "policy.pt",
               "provenance.json")
GRID_FILES = ("grid.json", "summary.json")
PER_TRIAL = ("time_limit_s",)
"""Overrides that may differ between the commands of one cell: each trial records its own (trial.json)."""
BEST = "best_policy.pt"
RESULTS = Path(__file__).resolve().parent / "results"


def same_weights(a: dict, b: dict) -> bool:
    """Whether two policy files' actors hold equal tensors."""
    return a["actor"].keys() == b["actor"].keys() and all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])


def half_policy(state: dict) -> dict:
    """The policy file ``state`` with its actors' floating-point tensors at half precision."""
    half = {k: v.half() if v.is_floating_point() else v for k, v in state["actor"].items()}
    plain = {k: v.half() if v.is_floating_point() else v for k, v in state["plain_actor"].items()}
    return {**state, "actor": half, "plain_actor": plain}


def loads_as_policy(path: Path, reference: dict, atol: float = 1e-2) -> bool:
    """Whether ``path`` loads into a plain actor whose mean actions stay within ``atol`` of
    ``reference``'s (a full-precision policy file's) on random observations."""
    from symslip.nets import MLPActor
    from symslip.sac.checkpoint import CheckpointError, load_checkpoint

    try:
        state = load_checkpoint(path)
    except CheckpointError:
        return False
    meta, hidden = reference["meta"], reference["config"]["hidden"]
    actors = []
    for s in (state, reference):
        actor = MLPActor(meta["obs_dim"], meta["act_dim"], hidden)
        try:
            actor.load_state_dict(s["plain_actor"])
        except (KeyError, RuntimeError):
            return False
        actors.append(actor.eval())
    obs = torch.randn(256, meta["obs_dim"], generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        a, b = (torch.tanh(actor(obs)[0]) for actor in actors)
    return bool((a - b).abs().max() <= atol)


def _copy_best(run: Path, dest: Path) -> str:
    """Copy run/best_policy.pt as described above; returns what was done."""
    from symslip.sac.checkpoint import load_checkpoint

    best = load_checkpoint(run / BEST)
    if (run / "policy.pt").is_file() and same_weights(best, load_checkpoint(run / "policy.pt")):
        return "same weights as policy.pt: left out"
    torch.save(half_policy(best), dest / BEST)
    if loads_as_policy(dest / BEST, best):
        return "kept at half precision"
    shutil.copy2(run / BEST, dest / BEST)
    return "kept (half precision did not load)"


def _finished(grid_dir: Path) -> tuple[list[Path], list[str]]:
    """The grid's finished or failed trial folders, and the names of the unfinished ones."""
    runs = sorted(p for p in (grid_dir / "trials").iterdir() if p.is_dir())
    done = [r for r in runs if (r / "eval.json").is_file() or (r / "error.txt").is_file()]
    return done, [r.name for r in runs if r not in done]


def _copy_trial(run: Path, out: Path, best: dict) -> None:
    out.mkdir(parents=True)
    for name in TRIAL_FILES:
        if (run / name).is_file():
            shutil.copy2(run / name, out / name)
    if (run / BEST).is_file():
        best[run.name] = _copy_best(run, out)


def _size(dest: Path) -> int:
    return sum(p.stat().st_size for p in dest.rglob("*") if p.is_file())


def collect(grid_dir: Path, dest: Path) -> dict:
    """Copy the grid in ``grid_dir`` into ``dest`` (which must not exist or be empty); returns
    {"trials": [names], "unfinished": [names], "best_policy": {name: what was done}, "bytes": size of dest}."""
    grid_dir, dest = Path(grid_dir), Path(dest)
    if not (grid_dir / "trials").is_dir():
        raise FileNotFoundError(f"{grid_dir} has no trials/ folder: is it a grid's --out?")
    if dest.exists() and any(dest.iterdir()):
        raise FileExistsError(f"{dest} already exists and is not empty (--add adds to an earlier copy)")
    runs, unfinished = _finished(grid_dir)
    best: dict[str, str] = {}
    for run in runs:
        _copy_trial(run, dest / "trials" / run.name, best)
    for name in GRID_FILES:
        if (grid_dir / name).is_file():
            shutil.copy2(grid_dir / name, dest / name)
    if (grid_dir / "report").is_dir():
        shutil.copytree(grid_dir / "report", dest / "report")
    return {"trials": [r.name for r in runs], "unfinished": unfinished, "best_policy": best, "bytes": _size(dest)}


def _same_trial(a: Path, b: Path) -> bool:
    """Whether two copies of a trial hold the same evaluation and final policy (or the same error)."""
    for name in ("eval.json", "error.txt", "policy.pt"):
        x, y = a / name, b / name
        if x.is_file() != y.is_file() or (x.is_file() and not filecmp.cmp(x, y, shallow=False)):
            return False
    return True


def _read(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def add(grid_dir: Path, dest: Path) -> dict:
    """Add the finished trials of ``grid_dir`` that ``dest`` (an earlier copy) lacks; returns what
    ``collect`` returns, plus "skipped": [names already there, the same]. Raises FileExistsError,
    copying nothing, when a trial already there differs, and ValueError when the grids' overrides differ
    (other than the wall-clock budget, which each trial's trial.json records)."""
    grid_dir, dest = Path(grid_dir), Path(dest)
    if not (grid_dir / "trials").is_dir():
        raise FileNotFoundError(f"{grid_dir} has no trials/ folder: is it a grid's --out?")
    if not (dest / "trials").is_dir():
        raise FileNotFoundError(f"{dest} has no trials/ folder: --add adds to an earlier copy")
    runs, unfinished = _finished(grid_dir)
    there = [r for r in runs if (dest / "trials" / r.name).exists()]
    differ = [r.name for r in there if not _same_trial(r, dest / "trials" / r.name)]
    if differ:
        raise FileExistsError(f"{dest} already holds a different copy of {', '.join(differ)}: nothing added")
    old_grid, new_grid = _read(dest / "grid.json"), _read(grid_dir / "grid.json")
    mine, theirs = old_grid.get("overrides"), new_grid.get("overrides")
    if mine is not None and theirs is not None:  # a trial's own budget is in its trial.json
        keys = sorted(k for k in {**mine, **theirs} if k not in PER_TRIAL and mine.get(k) != theirs.get(k))
        if keys:
            raise ValueError(f"{grid_dir}'s overrides differ from {dest}'s in {', '.join(keys)}: not the same cell")
    new = [r for r in runs if r not in there]
    best: dict[str, str] = {}
    for run in new:
        _copy_trial(run, dest / "trials" / run.name, best)
    commands = old_grid.get("commands", []) + [c for c in new_grid.get("commands", []) if c not in old_grid.get("commands", [])]
    trials = old_grid.get("trials", []) + [t for t in new_grid.get("trials", []) if t not in old_grid.get("trials", [])]
    _write_json(dest / "grid.json", {**old_grid, **new_grid, "commands": commands, "trials": trials})
    old, extra = _read(dest / "summary.json"), _read(grid_dir / "summary.json")
    names = {r.name for r in new}
    added = {"completed": [n for n in extra.get("completed", []) if n in names],
             "failed": {k: v for k, v in extra.get("failed", {}).items() if k in names},
             "ended": {k: v for k, v in extra.get("ended", {}).items() if k in names},
             "wall_time_s": old.get("wall_time_s", extra.get("wall_time_s"))}
    _write_json(dest / "summary.json", _merged(dest / "summary.json", added))
    return {"trials": [r.name for r in new], "skipped": [r.name for r in there], "unfinished": unfinished,
            "best_policy": best, "bytes": _size(dest)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("grid", type=Path, help="the grid's --out folder")
    ap.add_argument("name", help=f"the copy goes to {RESULTS}/NAME")
    ap.add_argument("--add", action="store_true", help="add the trials NAME lacks to an earlier copy of the cell")
    args = ap.parse_args(argv)
    dest = RESULTS / args.name
    try:
        done = (add if args.add else collect)(args.grid, dest)
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(done['trials'])} trials -> {dest} ({done['bytes'] / 1e6:.1f} MB)")
    for name in done.get("skipped", []):
        print(f"already there, the same: {name}")
    if args.add and done["trials"]:
        print(f"redo the report: symslip report {dest}")
    for name in done["unfinished"]:
        print(f"not collected (unfinished): {name}")
    for name, what in done["best_policy"].items():
        print(f"{name}/{BEST}: {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
