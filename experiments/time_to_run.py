"""Time to running: train configurations for a wall-clock (or step) budget and report, per seed, the
env steps and seconds at which the deterministic evaluation episode (held-aside seeds, the task's ε)
first reaches 100 / 250 / 500 / 1000 steps inside the bound, plus the final policy's cost of
transport and forward speed.

    .venv/bin/python experiments/time_to_run.py --robot bolt --speed 1.05 --seeds 3 --budget-s 1800 \\
        --variant paper=paper --variant default=default --out runs/ttr_bolt
    .venv/bin/python experiments/time_to_run.py --quick          # a 2-minute smoke run of the instrument
    .venv/bin/python experiments/time_to_run.py --robot solo --speed 0.96 --seeds 5 --ablate default \
        --steps 300000 --budget-s 0 --out runs/ablation_solo     # the default less each lever, equal env steps

A variant is ``LABEL=PRESET[,field=value,...]``. Runs train one after another (``--jobs 2`` runs two
at a time, one per core: wall-clock figures then compare only within one invocation); ``--batch``
trains each variant's seeds in one process with one batched update (:mod:`symslip.sac.seed_batch`),
each seed's wall-clock then the batch's; ``--train-on N`` trains each run that reached a 1 000-step
evaluation N env steps further and assesses that final policy (a fixed budget's, not the first that
passed). Re-running the
same command resumes unfinished runs and skips finished ones; SIGTERM or Ctrl-C stops the runs in
training (SIGTERM to each; rerun, it resumes from its last periodic checkpoint) and starts no more. Writes ``OUT/summary.json``,
``OUT/summary.md`` (the table and the gait spread across seeds) and ``OUT/time_to_run.png`` (eval
length against wall-clock); per run ``eval.json`` (fresh evaluation episodes), ``gait.mp4`` (the
longest of them), ``grf.png`` (its vertical ground reaction forces against the SLIP's) and ``summary.json``.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

THRESHOLDS = (100, 250, 500, 1000)
SYMSLIP = str(Path(sys.executable).with_name("symslip"))
_children: set[subprocess.Popen] = set()  # the training runs now going
_lock = threading.Lock()
_stopping = threading.Event()


def parse_variant(text: str) -> tuple[str, str, dict]:
    """"label=preset,field=value,..." -> (label, preset, fields); values parsed as JSON when they are
    (a comma splits fields only where a ``field=`` follows it, so ``hidden=[128,128]`` is one value)."""
    label, sep, rest = text.partition("=")
    if not sep or not rest:
        raise ValueError(f"--variant expects LABEL=PRESET[,field=value...], got {text!r}")
    from symslip.cli import parse_set

    preset, *items = re.split(r",(?=\s*\w+=)", rest)
    return label, preset, parse_set(items, f"--variant {label}")


def train_one(run: Path, preset: str, fields: dict, common: dict, train_on: int = 0) -> None:
    """Start (or resume) one run through the CLI; its log goes to RUN.log. With ``train_on`` > 0 a run
    that reached a 1 000-step evaluation then trains that many env steps more (:func:`train_further`)."""
    sets = {**common, **fields}
    if not (run / "policy.pt").is_file():
        cmd = [SYMSLIP, "train", "--no-progress"]
        if (run / "checkpoints" / "latest").is_file():
            cmd += ["--resume", str(run)]
        else:
            cmd += ["--preset", preset, "--out", str(run)]
        for key, value in sets.items():
            cmd += ["--set", f"{key}={json.dumps(value)}"]
        run.parent.mkdir(parents=True, exist_ok=True)
        _launch(cmd, run.with_suffix(".log"))
    if train_on and (run / "policy.pt").is_file():
        train_further(run, train_on)


def train_further(run: Path, steps: int) -> None:
    """Train a run that first reached a 1 000-step evaluation at env step N on to N + ``steps`` env steps
    (no early stop; its budget still holds), so that the final policy assessed is the one a fixed
    budget gives, not the first that passed; nothing when it did not reach 1 000 or is there already."""
    rows = eval_rows(run)
    reach = first_reach(rows, THRESHOLDS[-1])
    if reach is None or rows[-1]["step"] >= reach["step"] + steps:
        return
    _launch([SYMSLIP, "train", "--no-progress", "--resume", str(run), "--set", "stop_eval_length=0",
             "--set", f"total_steps={reach['step'] + steps}"], run.with_suffix(".log"))


def _launch(cmd: list[str], log_path: Path) -> None:
    """Run ``cmd`` (unless stopping), its output appended to ``log_path``; CalledProcessError if it fails."""
    with open(log_path, "a") as log, _lock:
        if _stopping.is_set():
            return
        child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        _children.add(child)
    try:
        code = child.wait()
    finally:
        with _lock:
            _children.discard(child)
    if code and not _stopping.is_set():
        raise subprocess.CalledProcessError(code, cmd)


def train_batch(runs: list[Path], preset: str, fields: list[dict], common: dict) -> None:
    """Start (or resume) the seeds ``runs`` of one variant in one process (``symslip train --seeds``)."""
    if all((run / "policy.pt").is_file() for run in runs):
        return
    out = runs[0].parent
    started = [(run / "checkpoints" / "latest").is_file() for run in runs]
    if any(started) and not all(started):
        raise ValueError(f"{out}: some seeds of the batch have started and some have not; resume or remove them")
    seeds = ",".join(str(f["seed"]) for f in fields)
    cmd = [SYMSLIP, "train", "--no-progress"]
    cmd += ["--resume", str(out)] if all(started) else ["--preset", preset, "--seeds", seeds, "--out", str(out)]
    for key, value in {**common, **{k: v for k, v in fields[0].items() if k != "seed"}}.items():
        cmd += ["--set", f"{key}={json.dumps(value)}"]
    out.mkdir(parents=True, exist_ok=True)
    _launch(cmd, out / "batch.log")


def stop_runs() -> None:
    """SIGTERM to every run in training, wait for them to end; start no more."""
    with _lock:
        _stopping.set()
        going = list(_children)
    for child in going:
        child.terminate()
    for child in going:
        child.wait()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def eval_rows(run: Path) -> list[dict]:
    with open(run / "eval.csv") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def first_reach(rows: list[dict], threshold: int) -> dict | None:
    """The first evaluation whose mean length reaches ``threshold`` (its step and wall_s), or None."""
    for row in rows:
        if row["length"] >= threshold:
            return {"step": int(row["step"]), "wall_s": row["wall_s"]}
    return None


def summarise(run: Path, final_eval_episodes: int) -> dict:
    """The run's time to thresholds, final evaluation (on fresh starts) and gait; cached in
    RUN/summary.json (redone when policy.pt is newer, or the number or the starts of the final
    episodes differ; only the gait is redone when it was measured by an older ``gait_properties``)."""
    from symslip.analysis.evaluate import TEST_SEED
    from symslip.analysis.report import GAIT_PROPERTIES_VERSION, gait_properties

    cache = run / "summary.json"
    if cache.is_file() and cache.stat().st_mtime >= (run / "policy.pt").stat().st_mtime:
        cached = json.loads(cache.read_text())
        final = cached["final"]
        if len(final["episode_lengths"]) == final_eval_episodes and final.get("seed") == TEST_SEED:
            if cached.get("gait_version") != GAIT_PROPERTIES_VERSION:
                gait = gait_properties(run)
                cached.update(gait=gait["properties"], profile=gait["profile"], gait_version=gait["version"])
                cache.write_text(json.dumps(cached, indent=2) + "\n")
            return cached
    out = _summarise(run, final_eval_episodes)
    cache.write_text(json.dumps(out, indent=2) + "\n")
    return out


def _summarise(run: Path, final_eval_episodes: int) -> dict:
    from symslip.analysis.evaluate import evaluate
    from symslip.analysis.report import gait_properties

    rows = eval_rows(run)
    result = evaluate(run, episodes=final_eval_episodes, video=run / "gait.mp4", video_episode="longest",
                      grf=run / "grf.png")
    (run / "eval.json").write_text(json.dumps(result, indent=2) + "\n")  # what `symslip eval RUN --json` writes
    gait = gait_properties(run)  # one deterministic rollout: periodicity, limb coordination, profiles
    final = {k: result[k] for k in ("episode_length", "return", "forward_speed", "cost_of_transport", "seed",
                                    "symmetry_error", "episode_lengths", "end_reasons")}
    if "gait" in result:  # the fresh episodes' gait classes (those long enough to have one)
        final["gait"] = {k: result["gait"][k] for k in ("gait", "classes", "skipped")}
    return {"run": str(run), "evals": len(rows), "last_step": int(rows[-1]["step"]) if rows else 0,
            "last_wall_s": rows[-1]["wall_s"] if rows else 0.0,
            "best_length": max((r["length"] for r in rows), default=0.0),
            "reach": {str(t): first_reach(rows, t) for t in THRESHOLDS},
            "final": final, "gait": gait["properties"], "profile": gait["profile"], "gait_version": gait["version"]}


def ablation_variants(preset: str, robot: str, bound: str) -> list[tuple[str, str, dict]]:
    """``preset`` itself and, one variant each, ``preset`` less each of its levers (``no-<lever>``:
    the lever's fields at the paper's values, :func:`symslip.sac.presets.ablations`)."""
    from symslip.sac.presets import ablations

    return [(preset, preset, {})] + [(f"no-{slug}", preset, off)
                                     for slug, off in ablations(preset, robot=robot, bound=bound).items()]


def variants_table(summary: dict) -> str:
    """Markdown: one row per variant, its seeds together: how many reached a 1 000-step evaluation, the
    median (and range of) env steps it took them, the fresh episodes that lasted 1 000 steps, the gaits."""
    from symslip.sac.presets import LEVERS

    lines = ["| variant | what it changes | seeds → 1 000 | env steps to 1 000: median (range) "
             "| fresh episodes of 1 000 | gaits |", "|---|---|---|---|---|---|"]
    for label, seeds in summary["variants"].items():
        steps = sorted(s["reach"]["1000"]["step"] for s in seeds.values() if s["reach"]["1000"])
        lengths = [n for s in seeds.values() for n in s["final"]["episode_lengths"]]
        gaits = Counter(s["gait"].get("gait", "—") for s in seeds.values())
        slug = label[len("no-"):] if label.startswith("no-") else None
        what = f"without {LEVERS[slug][0]}" if slug in LEVERS else "—"
        median = (f"{np.median(steps) / 1e3:.0f}k ({steps[0] / 1e3:.0f}k–{steps[-1] / 1e3:.0f}k)" if steps else "—")
        lines.append(f"| {label} | {what} | {len(steps)} / {len(seeds)} | {median} "
                     f"| {sum(n >= 1000 for n in lengths)} / {len(lengths)} "
                     f"| {', '.join(f'{g} ×{k}' for g, k in sorted(gaits.items()))} |")
    return "\n".join(lines)


def coordination(g: dict) -> str:
    """The gait rollout's alternation fraction (bipeds: successive touch-downs by the other foot alone;
    quadrupeds: by the other diagonal pair) and, for quadrupeds, the diagonal pairs' contact correlation."""
    alt = "—" if g.get("alternation_fraction") is None else f"{g['alternation_fraction']:.2f}"
    return alt + (f" / {g['contact_corr_diagonal']:+.2f}" if "contact_corr_diagonal" in g else "")


def table(summary: dict) -> str:
    """Markdown: one row per variant and seed, time-to-threshold as 'steps / seconds'."""
    from symslip.analysis.evaluate import describe_end_reasons

    head = "| variant | seed | " + " | ".join(f"→{t}" for t in THRESHOLDS) + \
        " | best eval length | final eval length | ended by | forward speed | CoT | gait | alternation / diagonal corr " \
        "| periodicity z / ẋ | trained |"
    lines = [head, "|" + "---|" * (len(THRESHOLDS) + 11)]
    for label, seeds in summary["variants"].items():
        for seed, s in seeds.items():
            reach = [f"{r['step'] / 1e3:.0f}k / {r['wall_s'] / 60:.1f} min" if r else "—"
                     for r in (s["reach"][str(t)] for t in THRESHOLDS)]
            f = s["final"]
            cot = "—" if f["cost_of_transport"] is None else f"{f['cost_of_transport']:.2f}"
            g = s["gait"]
            per = (f"{g['periodicity_z']:.2f} / {g['periodicity_xdot']:.2f}" if "periodicity_z" in g
                   else "— (under one cycle + 20 steps)")
            ends = describe_end_reasons(f.get("end_reasons", {})) or "—"
            lines.append(f"| {label} | {seed} | " + " | ".join(reach) +
                         f" | {s['best_length']:.0f} | {f['episode_length']:.0f} | {ends} | {f['forward_speed']:.2f} | {cot} "
                         f"| {g.get('gait', '—')} | {coordination(g)} | {per} "
                         f"| {s['last_step'] / 1e3:.0f}k / {s['last_wall_s'] / 60:.1f} min |")
    return "\n".join(lines)


SPREAD_KEYS = ("episode_length", "forward_speed", "flight_fraction", "cost_of_transport", "periodicity_z",
               "periodicity_xdot", "alternation_fraction", "double_support_fraction", "peak_grf_ratio")


def spread(summary: dict) -> str:
    """Markdown: the gait properties of each variant's final policies, mean ± std across its seeds
    (the paper's claim is that the SLIP bound makes this spread small)."""
    from symslip.analysis.gait import across_seeds

    head = "| variant | seeds | " + " | ".join(SPREAD_KEYS) + " | contact correlations | gaits |"
    lines = [head, "|" + "---|" * (len(SPREAD_KEYS) + 4)]
    for label, seeds in summary["variants"].items():
        props = [{k: v for k, v in s["gait"].items() if isinstance(v, float)} for s in seeds.values()]
        if not props:
            continue
        stats = across_seeds(props)
        cells = [(f"{stats[k]['mean']:.3g} ± {stats[k]['std']:.2g}" +
                  (f" (n={stats[k]['n']})" if stats[k]["n"] < len(props) else "")) if k in stats else "—"
                 for k in SPREAD_KEYS]
        corr = ", ".join(f"{k[len('contact_corr_'):]} {v['mean']:+.2f} ± {v['std']:.2f}"
                         for k, v in stats.items() if k.startswith("contact_corr_")) or "—"
        gaits = ", ".join(sorted({s["gait"].get("gait", "—") for s in seeds.values()}))
        lines.append(f"| {label} | {len(props)} | " + " | ".join(cells) + f" | {corr} | {gaits} |")
    return "\n".join(lines)


def _starts(summary: dict):
    """(label, seed, the run's provenance.json entries: one per start and resume) for every run."""
    from symslip.sac.provenance import read

    for label, seeds in summary["variants"].items():
        for seed, s in seeds.items():
            yield label, seed, read(Path(s["run"]))


def machines(summary: dict) -> str:
    """Which machines trained the seeds (RUN/provenance.json: CPU, torch's kernel set, cores): a seed's
    numbers repeat bit for bit only on the same kind of CPU."""
    seen: dict[str, list[str]] = {}
    for label, seed, entries in _starts(summary):
        kinds = list(dict.fromkeys(  # in the order the run was started and resumed
            f"{e['cpu']} ({e['cpu_capability']}, {e['cores']} cores, torch {e['packages']['torch']})"
            for e in entries)) or ["not recorded (trained before provenance.json)"]
        seen.setdefault(" then ".join(kinds), []).append(f"{label} {seed}")
    return "Machines: " + "; ".join(f"{kind}: {', '.join(runs)}" for kind, runs in seen.items()) + "."


def machine_state(summary: dict) -> str:
    """Each run's machine state at its starts (RUN/provenance.json): the one-thread 256³ matmul speed
    and the load average. Wall-clock compares only between runs whose machine ran at one speed."""
    parts = []
    for label, seed, entries in _starts(summary):
        starts = [f"{e['matmul_gflops']:.0f} GFLOP/s, load {e['load_average']:.1f}"
                  for e in entries if e.get("matmul_gflops") is not None]
        if starts:
            parts.append(f"{label} {seed}: {'; '.join(starts)}")
    return ("Machine state at each start (one-thread 256³ float32 matmul, load average): "
            + " | ".join(parts) + ".") if parts else ""


def plot(summary: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, (label, seeds) in zip(colours * 4, summary["variants"].items()):
        for i, s in enumerate(seeds.values()):
            rows = eval_rows(Path(s["run"]))
            ax.plot([r["wall_s"] / 60 for r in rows], [r["length"] for r in rows], color=c, alpha=0.8,
                    label=label if i == 0 else None)
    for t in THRESHOLDS:
        ax.axhline(t, color="grey", lw=0.5, ls=":")
    ax.set(xlabel="wall-clock [min]", ylabel="deterministic eval episode length [steps]", yscale="log",
           title=f"{summary['robot']} {summary['speed']:g} m/s, {summary['bound']} bound: time to running")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="bolt")
    p.add_argument("--speed", type=float, default=1.05)
    p.add_argument("--bound", default="slip")
    p.add_argument("--variant", action="append", default=[], metavar="LABEL=PRESET[,field=value...]")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--budget-s", type=float, default=3600.0, help="training wall-clock per run")
    p.add_argument("--steps", type=int, default=5_000_000, help="env-step cap per run")
    p.add_argument("--eval-interval", type=int, default=5000)
    p.add_argument("--jobs", type=int, default=1, help="runs trained at the same time")
    p.add_argument("--batch", action="store_true",
                   help="train each variant's seeds in one process with one batched update (symslip train --seeds)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads per run (default: this machine's cores divided among the jobs)")
    p.add_argument("--final-episodes", type=int, default=5)
    p.add_argument("--train-on", type=int, default=0, metavar="STEPS",
                   help="after a run's first 1 000-step evaluation, train it this many env steps more and assess "
                        "that final policy (default 0: the policy of that evaluation)")
    p.add_argument("--ablate", metavar="PRESET", default=None,
                   help="variants: PRESET and PRESET less each of its levers in turn (no-<lever>, symslip.sac.presets.LEVERS)")
    p.add_argument("--quick", action="store_true", help="smoke size: 1 seed, 90 s, default vs paper")
    p.add_argument("--summarise-only", action="store_true",
                   help="train nothing; summarise the finished runs (policy.pt) of the given variants and seeds")
    p.add_argument("--out", type=Path, default=Path("runs/time_to_run"))
    args = p.parse_args(argv)
    if args.quick:
        args.seeds, args.budget_s, args.eval_interval = 1, 90.0, 2000
        args.variant = args.variant or ["paper=paper", "default=default"]
    if args.batch and args.train_on:
        p.error("--train-on trains each run on alone; it does not combine with --batch")
    if args.ablate is not None and args.variant:
        p.error("--ablate makes the variants; it does not combine with --variant")
    try:
        variants = (ablation_variants(args.ablate, args.robot, args.bound) if args.ablate is not None else
                    [parse_variant(v) for v in (args.variant or ["paper=paper", "default=default"])])
    except ValueError as e:
        p.error(str(e))
    common = {"robot": args.robot, "speed": args.speed, "bound": args.bound, "total_steps": args.steps,
              "time_limit_s": args.budget_s, "eval_interval": args.eval_interval, "stop_eval_length": 1000,
              "checkpoint_interval": 50_000,
              "threads": args.threads or max(1, len(os.sched_getaffinity(0)) // args.jobs)}
    jobs = [(args.out / label / f"seed{seed}", preset, {**fields, "seed": seed})
            for label, preset, fields in variants for seed in range(args.first_seed, args.first_seed + args.seeds)]
    if not args.summarise_only:
        signal.signal(signal.SIGTERM, _interrupt)
        pool = ThreadPoolExecutor(args.jobs)
        try:
            if args.batch:
                futures = [pool.submit(train_batch, [jobs[i][0] for i in group], jobs[group[0]][1],
                                       [jobs[i][2] for i in group], common)
                           for group in np.array_split(np.arange(len(jobs)), len(variants))]
            else:
                futures = [pool.submit(train_one, run, preset, fields, common, args.train_on)
                           for run, preset, fields in jobs]
            for future in futures:
                future.result()
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            stop_runs()
            print(f"time_to_run: interrupted; the same command resumes the runs in {args.out}", file=sys.stderr)
            return 130
        finally:
            pool.shutdown()
    summary = {"robot": args.robot, "speed": args.speed, "bound": args.bound, "budget_s": args.budget_s,
               "jobs": args.jobs, "train_on": args.train_on, "command": " ".join(sys.argv), "variants": {}}
    for (label, _, _), group in zip(variants, np.array_split(np.arange(len(jobs)), len(variants))):
        done = [i for i in group if (jobs[i][0] / "policy.pt").is_file()]
        summary["variants"][label] = {str(jobs[i][2]["seed"]): summarise(jobs[i][0], args.final_episodes)
                                      for i in done}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = table(summary) + "\n\nBy variant:\n\n" + variants_table(summary) + "\n\nGait of the final policies across seeds (one deterministic 1 000-step rollout each; " \
        "—: not measurable, the episode is shorter than one SLIP period + 20 steps, or for the gait class and " \
        "alternation than 300 steps; gait classes, alternation, double support and the peak GRF ratio (per-leg peak " \
        "vertical force against the SLIP reference's) as defined in symslip/analysis/gait.py):\n\n" + spread(summary) \
        + "\n\n" + machines(summary) + (f"\n\n{state}" if (state := machine_state(summary)) else "")
    (args.out / "summary.md").write_text(md + "\n")
    plot(summary, args.out / "time_to_run.png")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
