"""The results tables, generated from the result files under ``experiments/results/``.

    python experiments/tables.py            # write every table into its Markdown file
    python experiments/tables.py --check    # exit 1 when a committed table disagrees with the result files

A table lives between ``<!-- table:NAME:begin -->`` and ``<!-- table:NAME:end -->`` in its file:

- ``results`` (``README.md``, ``experiments/results/README.md``): one row per grid cell and variant
  (robot × speed × bound × symmetry): seeds that reached a 1 000-step mean evaluation, their median
  env steps to it, the gait of each seed, the cell's page;
- ``variants`` and ``trials`` (each cell's ``README.md``): the same rows for the cell, and one row per trial;
- ``seeds`` (``time_to_run_*/README.md``): the default's seeds, env steps and minutes to 100, 250, 500
  and 1 000 steps;
- ``levers`` (``levers/README.md``): each probe of a lever, its seeds;
- ``gaits`` (``gaits/README.md``): each gait-lever probe, its gait fields, seeds and gaits.

Every figure comes from a run folder's ``config.json``, ``eval.csv`` (the periodic deterministic
evaluation) and ``eval.json`` (fresh episodes after training).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import re
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"
TARGET = 1000
"""A run has learnt the task when its mean deterministic evaluation first lasts this many steps."""
THRESHOLDS = (100, 250, 500, 1000)
CELLS = ("bolt_1.05", "bolt_2.10", "solo_0.60", "solo_0.96")
TIME_TO_RUN = ("time_to_run_bolt_1.05", "time_to_run_solo_0.96", "time_to_run_solo12_0.96", "time_to_run_go1_1.10",
               "time_to_run_a1_1.06")
BOUNDS = {"slip": "SLIP", "const": "constant"}
SEED_BATCH = ("time_to_run_bolt_1.05_seed_batch",)
"""Time-to-run folders of seeds trained in one process (a seeds table, no row of the robots table)."""
SYMMETRIES = ("equivariant", "loss+augment", "none")


class TableError(ValueError):
    """A result folder or a Markdown file cannot give its table (missing file, missing markers)."""


def _marker(name: str, end: bool) -> str:
    return f"<!-- table:{name}:{'end' if end else 'begin'} -->"


def load_run(run: Path) -> dict:
    """One run folder: its config, its periodic evaluations (step, wall_s, length) and its fresh episodes."""
    try:
        config = json.loads((run / "config.json").read_text())
        with open(run / "eval.csv", newline="") as f:
            evals = [{k: float(row[k]) for k in ("step", "wall_s", "length")} for row in csv.DictReader(f)]
    except (OSError, KeyError, ValueError) as e:
        raise TableError(f"{run}: not a run folder with config.json and eval.csv ({e})") from None
    fresh = json.loads((run / "eval.json").read_text()) if (run / "eval.json").is_file() else {}
    return {"run": run, "config": config, "evals": evals, "eval": fresh}


def first_reach(evals: list[dict], threshold: int) -> dict | None:
    """The first periodic evaluation whose mean length reaches ``threshold`` (None: never)."""
    return next((e for e in evals if e["length"] >= threshold), None)


def seed_gait(fresh: dict) -> str:
    """The gait class of a run's fresh episodes (``eval.json``); ``—`` when they are too short to class."""
    gait = fresh.get("gait")
    return (gait.get("gait") if isinstance(gait, dict) else None) or "—"


def _kilo(steps: float) -> str:
    return f"{steps / 1000:.0f}k"


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min"


def _episodes(fresh: dict) -> str:
    """Fresh-episode lengths, the full ones counted: ``1 000 ×4, 30``."""
    lengths = [int(n) for n in fresh.get("episode_lengths", [])]
    if not lengths:
        return "—"
    full = lengths.count(TARGET)
    rest = ", ".join(str(n) for n in sorted((n for n in lengths if n != TARGET), reverse=True))
    head = f"1 000 ×{full}" if full else ""
    return ", ".join(p for p in (head, rest) if p)


def _num(value, fmt: str) -> str:
    return "—" if value is None else format(value, fmt)


def cell_runs(cell: Path) -> list[dict]:
    """The trials of a cell folder (``trials/*/``), ordered by bound, symmetry and seed."""
    runs = [load_run(c.parent) for c in (cell / "trials").glob("*/config.json")]
    if not runs:
        raise TableError(f"{cell}: no trials/*/config.json")
    order = {s: i for i, s in enumerate(SYMMETRIES)}
    return sorted(runs, key=lambda r: (list(BOUNDS).index(r["config"]["bound"]),
                                       order.get(r["config"]["symmetry"], 9), r["config"]["seed"]))


def _variants(runs: list[dict]) -> dict[tuple[str, str], list[dict]]:
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in runs:
        groups.setdefault((r["config"]["bound"], r["config"]["symmetry"]), []).append(r)
    return groups


def variant_rows(cell: Path, link: str | None) -> list[str]:
    """One row per variant of a cell: reached / seeds, median env steps to 1 000, gait per seed."""
    runs = cell_runs(cell)
    robot, speed = runs[0]["config"]["robot"], runs[0]["config"]["speed"]
    rows = []
    for (bound, symmetry), group in _variants(runs).items():
        hits = [h["step"] for h in (first_reach(r["evals"], TARGET) for r in group) if h is not None]
        median = _kilo(statistics.median(hits)) if hits else "—"
        gaits = ", ".join(seed_gait(r["eval"]) for r in group)
        page = f" | [{cell.name}]({link})" if link else ""
        rows.append(f"| {robot.capitalize()} | {speed:.2f} | {BOUNDS[bound]} | {symmetry} | {len(hits)}/{len(group)} "
                    f"| {median} | {gaits}{page} |")
    return rows


VARIANTS = tuple((b, sym) for b in BOUNDS for sym in SYMMETRIES)


def variant_summary(group: list[dict]) -> str:
    """``**5/5**, 125k, run ×5``: seeds that reached 1 000 / seeds (bold when all did), their median env
    steps to it, and the gait classes of the seeds' fresh episodes, counted (seeds too short to class left out)."""
    hits = [h["step"] for h in (first_reach(r["evals"], TARGET) for r in group) if h is not None]
    reached = f"{len(hits)}/{len(group)}"
    parts = [f"**{reached}**" if len(hits) == len(group) else reached]
    if hits:
        parts.append(_kilo(statistics.median(hits)))
    gaits = [seed_gait(r["eval"]) for r in group]
    counts = sorted({g: gaits.count(g) for g in gaits if g != "—"}.items(), key=lambda kv: (-kv[1], kv[0]))
    parts += [f"{g} ×{n}" for g, n in counts]
    return ", ".join(parts)


def results_table(link_base: Path) -> str:
    """The ``results`` table, one row per cell and one column per variant; links relative to ``link_base``
    (the folder of the file it goes in)."""
    head = ["| cell | " + " | ".join(f"{BOUNDS[b]}, {sym}" for b, sym in VARIANTS) + " |",
            "|---|" + "---|" * len(VARIANTS)]
    rows = []
    for name in CELLS:
        runs = cell_runs(RESULTS / name)
        c = runs[0]["config"]
        groups = _variants(runs)
        link = os.path.relpath(RESULTS / name / "README.md", link_base)
        rows.append(f"| [{c['robot'].capitalize()} {c['speed']:.2f} m/s]({link}) | "
                    + " | ".join(variant_summary(groups[v]) if v in groups else "—" for v in VARIANTS) + " |")
    caption = ("Seeds whose mean deterministic evaluation reached 1 000 steps / seeds (bold: all), their median "
               "env steps to it, the gait classes of the seeds' fresh episodes (seeds too short to class left out).")
    return "\n".join(head + rows + ["", caption])


def variants_table(cell: Path) -> str:
    head = ["| robot | speed [m/s] | bound | symmetry | reached 1 000 | median env steps to 1 000 (of those) | gait per seed |",
            "|---|---|---|---|---|---|---|"]
    return "\n".join(head + variant_rows(cell, None))


def trials_table(cell: Path) -> str:
    """One row per trial: env steps and minutes to 1 000 (or the best mean evaluation and the training
    it had), its fresh episodes, gait, forward speed and cost of transport."""
    head = ["| bound | symmetry | seed | → 1 000 (env steps / wall-clock) | trained | best mean evaluation "
            "| fresh episodes | gait | forward speed [m/s] | CoT |", "|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for r in cell_runs(cell):
        c, ev, fresh = r["config"], r["evals"], r["eval"]
        hit = first_reach(ev, TARGET)
        reach = f"**{_kilo(hit['step'])} / {_minutes(hit['wall_s'])}**" if hit else "—"
        trained = f"{_kilo(ev[-1]['step'])} / {_minutes(ev[-1]['wall_s'])}" if ev else "—"
        best = f"{max(e['length'] for e in ev):.0f}" if ev else "—"
        rows.append(f"| {BOUNDS[c['bound']]} | {c['symmetry']} | {c['seed']} | {reach} | {trained} | {best} "
                    f"| {_episodes(fresh)} | {seed_gait(fresh)} | {_num(fresh.get('forward_speed'), '.2f')} "
                    f"| {_num(fresh.get('cost_of_transport'), '.2f')} |")
    return "\n".join(head + rows)


def seed_runs(folder: Path) -> list[dict]:
    runs = [load_run(c.parent) for c in sorted(folder.glob("seed*/config.json"))]
    if not runs:
        raise TableError(f"{folder}: no seed*/config.json")
    return sorted(runs, key=lambda r: r["config"]["seed"])


def seeds_table(folder: Path) -> str:
    """The default's seeds in a time-to-run folder: env steps / minutes to each threshold."""
    head = ["| seed | " + " | ".join(f"→ {t:,}".replace(",", " ") for t in THRESHOLDS)
            + " | fresh episodes | gait | CoT |", "|---|" + "---|" * (len(THRESHOLDS) + 3)]
    rows, hits = [], []
    for r in seed_runs(folder):
        cells = []
        for t in THRESHOLDS:
            h = first_reach(r["evals"], t)
            cells.append(f"{_kilo(h['step'])} / {_minutes(h['wall_s'])}" if h else "—")
        full = first_reach(r["evals"], TARGET)
        if full:
            hits.append(full)
        rows.append(f"| {r['config']['seed']} | " + " | ".join(cells)
                    + f" | {_episodes(r['eval'])} | {seed_gait(r['eval'])} | {_num(r['eval'].get('cost_of_transport'), '.2f')} |")
    n = len(rows)
    summary = (f"\n\n{len(hits)} of {n} seeds reach 1 000" + (
        f"; median {_kilo(statistics.median(h['step'] for h in hits))} env steps, "
        f"{_minutes(statistics.median(h['wall_s'] for h in hits))} (of those that reach it)" if hits else "") + ".")
    return "\n".join(head + rows) + summary


def robots_table(link_base: Path) -> str:
    """One row per time-to-run folder (robot, speed): the default's seeds that reached 1 000, their median
    env steps to it, fresh episodes of 1 000 steps, the gait per seed."""
    head = ["| robot | speed | Froude number | seeds reaching 1 000 | env steps to 1 000 (median) | fresh episodes of 1 000 steps | gait per seed |",
            "|---|---|---|---|---|---|---|"]
    rows = []
    for name in TIME_TO_RUN:
        runs = seed_runs(RESULTS / name)
        config = runs[0]["config"]
        r0 = _card_r0(config["robot"])
        hits = [h["step"] for r in runs if (h := first_reach(r["evals"], TARGET))]
        full = sum(1 for r in runs if [int(n) for n in r["eval"].get("episode_lengths", [])].count(TARGET) >= 4)
        gaits = [seed_gait(r["eval"]) for r in runs]
        counts = ", ".join(f"{g} ×{gaits.count(g)}" for g in sorted(set(gaits)))
        link = os.path.relpath(RESULTS / name / "README.md", link_base)
        rows.append(f"| [{config['robot']}]({link}) | {config['speed']:g} m/s | {config['speed'] ** 2 / (9.81 * r0):.2f} "
                    f"| {len(hits)}/{len(runs)} | {_kilo(statistics.median(hits)) if hits else '—'} "
                    f"| {full}/{len(runs)} seeds with ≥ 4 of 5 | {counts} |")
    return "\n".join(head + rows)


def _card_r0(robot: str) -> float:
    from symslip.robots import load_robot

    return load_robot(robot).r0


def levers_table(levers: Path) -> str:
    """Each probe folder ``levers/LEVER/PROBE/seed*/``: its seeds, how many reached 1 000 and at which env steps."""
    head = ["| lever | probe | configuration | seeds | reached 1 000 | env steps to 1 000 (per seed) |",
            "|---|---|---|---|---|---|"]
    rows = []
    # a folder without seed runs holds a lever's other measurements (robustness tables, diagnostics)
    for probe in sorted(p for p in levers.glob("*/*") if p.is_dir() and any(p.glob("seed*/config.json"))):
        runs = seed_runs(probe)
        hits = {r["config"]["seed"]: first_reach(r["evals"], TARGET) for r in runs}
        per_seed = ", ".join(f"s{s}: {_kilo(h['step']) if h else 'not reached (best ' + _best(r) + ')'}"
                             for (s, h), r in zip(hits.items(), runs))
        c = runs[0]["config"]
        rows.append(f"| {probe.parent.name} | [{probe.name}]({probe.relative_to(levers)}/) | "
                    f"{c['robot']} {c['speed']:.2f} m/s, preset `{c['preset']}` | {len(runs)} "
                    f"| {sum(h is not None for h in hits.values())}/{len(runs)} | {per_seed} |")
    return "\n".join(head + rows)


GAIT_FIELDS = {"clock": "none", "stance_bound": False, "stance_bound_from": 0, "stance_reward": 0.0,
               "reference": "paper", "apex_height": None, "leg_reward": 0.0, "leg_clearance": 0.0, "leg_scale": 0.25,
               "leg_lateral": False, "swing_reward": 0.0, "flight_bound": False, "flight_bound_from": 0,
               "flight_reward": 0.0, "start": "flight", "curriculum_steps": 100_000, "symmetry": "equivariant"}
"""The gait levers a gait probe may set, with the value that means "off" (for ``start``, ``curriculum_steps``
and ``symmetry``: the default's)."""


def gaits_table(gaits: Path) -> str:
    """Each gait probe ``gaits/ROBOT_SPEED/PROBE/seed*/``: the gait levers it sets, its seeds, how many
    reached 1 000 and at which env steps, the gait of each seed's fresh episodes."""
    head = ["| robot | probe | gait levers | seeds | reached 1 000 | env steps to 1 000 or best mean evaluation | gait per seed |",
            "|---|---|---|---|---|---|---|"]
    rows = []
    for probe in sorted(p for p in gaits.glob("*/*") if p.is_dir()):
        runs = seed_runs(probe)
        c = runs[0]["config"]
        levers = ", ".join(f"`{k}={json.dumps(c[k])}`" for k, off in GAIT_FIELDS.items() if c.get(k, off) != off)
        hits = [first_reach(r["evals"], TARGET) for r in runs]
        per_seed = ", ".join(f"s{r['config']['seed']}: " + (_kilo(h["step"]) if h else f"best {_best(r)} at "
                                                            f"{_kilo(r['evals'][-1]['step']) if r['evals'] else '—'}")
                             for r, h in zip(runs, hits))
        rows.append(f"| {probe.parent.name} | [{probe.name}]({probe.relative_to(gaits)}/) | {levers} | {len(runs)} "
                    f"| {sum(h is not None for h in hits)}/{len(runs)} | {per_seed} "
                    f"| {', '.join(seed_gait(r['eval']) for r in runs)} |")
    return "\n".join(head + rows)


def _best(run: dict) -> str:
    return f"{max(e['length'] for e in run['evals']):.0f}" if run["evals"] else "—"


def tables() -> dict[Path, dict[str, str]]:
    """Every table by the Markdown file it goes in and its name."""
    out: dict[Path, dict[str, str]] = {ROOT / "README.md": {"results": results_table(ROOT), "robots": robots_table(ROOT)},
                                       RESULTS / "README.md": {"results": results_table(RESULTS)}}
    for name in CELLS:
        out[RESULTS / name / "README.md"] = {"variants": variants_table(RESULTS / name),
                                             "trials": trials_table(RESULTS / name)}
    for name in TIME_TO_RUN + SEED_BATCH:
        out[RESULTS / name / "README.md"] = {"seeds": seeds_table(RESULTS / name)}
    out[RESULTS / "levers" / "README.md"] = {"levers": levers_table(RESULTS / "levers")}
    out[RESULTS / "gaits" / "README.md"] = {"gaits": gaits_table(RESULTS / "gaits")}
    return out


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def replace_block(text: str, name: str, body: str, where: str = "") -> str:
    """``text`` with the block between ``name``'s markers set to ``body`` (TableError: no markers)."""
    pattern = re.compile(re.escape(_marker(name, False)) + r"\n.*?" + re.escape(_marker(name, True)), re.S)
    if not pattern.search(text):
        raise TableError(f"{where}: no {_marker(name, False)} ... {_marker(name, True)} pair")
    return pattern.sub(lambda _: f"{_marker(name, False)}\n{body}\n{_marker(name, True)}", text, count=1)


def check(files: dict[Path, dict[str, str]] | None = None) -> list[str]:
    """The tables whose committed text disagrees with the result files (empty: all agree)."""
    problems = []
    for path, blocks in (files or tables()).items():
        text = path.read_text() if path.is_file() else ""
        for name, body in blocks.items():
            try:
                if replace_block(text, name, body, _rel(path)) != text:
                    problems.append(f"{_rel(path)}: table {name!r} disagrees with the result files")
            except TableError as e:
                problems.append(str(e))
    return problems


def write(files: dict[Path, dict[str, str]] | None = None) -> list[Path]:
    """Write every table into its file; returns the files changed."""
    changed = []
    for path, blocks in (files or tables()).items():
        text = path.read_text()
        new = text
        for name, body in blocks.items():
            new = replace_block(new, name, body, _rel(path))
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when a committed table disagrees (write nothing)")
    args = ap.parse_args(argv)
    try:
        if args.check:
            problems = check()
            for p in problems:
                print(p, file=sys.stderr)
            return 1 if problems else 0
        for path in write():
            print(f"wrote {_rel(path)}")
    except TableError as e:
        print(f"tables: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
