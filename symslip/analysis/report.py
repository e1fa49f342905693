"""Experiment report: training curves across seeds (Fig. 4), cost of transport per variant, gait
properties and their spread across seeds, centroidal velocities over the gait cycle (Fig. 5).

``symslip report EXPERIMENT_DIR`` reads ``EXPERIMENT_DIR/trials/*/`` (ordinary ``symslip train``
folders) and writes ``EXPERIMENT_DIR/report/`` with PNG figures and ``README.md`` linking them.
"""
from __future__ import annotations

import json
import os
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from symslip.analysis.curves import episode_rows, eval_rows
from symslip.analysis.evaluate import episode_gait, load_actor, new_record, policy_file, record_step
from symslip.analysis.claims import BUDGET_FACTOR, budget_check, check_claims
from symslip.analysis.gait import (GAIT_MIN_STEPS, GAIT_WARMUP_STEPS, across_seeds, cost_of_transport, own_periodicity,
                                   periodicity, phase_binned)
from symslip.sac.checkpoint import load_checkpoint
from symslip.sac.config import SACConfig
from symslip.sac.trainer import EVAL_SEED, make_config_env

VARIANT_KEYS = ("robot", "speed", "bound", "symmetry")


GAIT_PROPERTIES_VERSION = 3
"""Bumped when :func:`gait_properties` measures something new: caches of older versions are redone."""

GAIT_SCALARS = ("stride_period", "alternation_fraction", "together_fraction", "single_support_fraction",
                "double_support_fraction", "peak_grf_ratio", "peak_grf_ratio_smoothed", "peak_grf_per_leg_mg",
                "reference_peak_grf_per_leg_mg",
                "grf_rmse_mg", "grf_rmse_stance_mg", "mirror_asymmetry_lag0", "mirror_asymmetry_half_stride")
"""Scalars of :func:`symslip.analysis.gait.gait_metrics` that :func:`gait_properties` reports as they are."""


def _gait_props(m: dict) -> dict:
    """The flat properties of :func:`symslip.analysis.gait.gait_metrics`'s ``m`` (floats, the class,
    and the phase offsets as a dict: a circular quantity, not averaged across seeds as a float)."""
    props = {k: float(m[k]) for k in GAIT_SCALARS if m.get(k) is not None}
    props["flight_fraction"] = m["flight_fraction"]
    props.update({f"contact_corr_{k}": v for k, v in m["contact_correlations"].items()})
    props.update({f"duty_factor_{f}": v for f, v in m["duty_factors"].items()})
    props.update({f"support_fraction_{n}": v for n, v in enumerate(m["support_fractions"])})
    if m["phase_offsets"] is not None:
        props["phase_offsets"], props["phase_offset_peaks"] = m["phase_offsets"], m["phase_offset_peaks"]
    props["gait"] = m["gait"]
    return props


@torch.no_grad()
def gait_properties(run: Path, steps: int = 1000, seed: int = EVAL_SEED) -> dict:
    """Roll out the deterministic policy of a run once, from the start ``env.reset(seed=seed)`` (by
    default a fresh one: the periodic evaluation starts from ``episode_seed(EVAL_SEED, k)``), and
    measure its gait.

    Returns scalar properties (episode length, forward speed, fraction of steps with no foot on the
    ground, cost of transport, CoM height and its std, std of the forward velocity, the fraction of
    steps with the base upright (its up axis within 60° of vertical), periodicity of CoM height and
    forward velocity at the SLIP period when the episode lasts one period + 20 steps, and of CoM
    height at its own period, ``periodicity_own_z`` and ``com_height_period``, where it oscillates:
    :func:`~symslip.analysis.gait.own_periodicity`) and, when it
    lasts :data:`~symslip.analysis.gait.GAIT_MIN_STEPS`, the gait measured by
    :func:`symslip.analysis.evaluate.episode_gait` after its first
    :data:`~symslip.analysis.gait.GAIT_WARMUP_STEPS` steps (:func:`_gait_props`: stride period,
    contact correlations ``contact_corr_*``, alternation, support fractions — ``flight_fraction``
    then over those steps —, duty factors, phase offsets, peak GRF against the SLIP reference's,
    mirror asymmetry, and ``gait``: the class, or ``tumbling`` when the base is upright in under 95 %
    of the steps); and the phase-binned base-frame centroidal velocities ``profile`` (for Fig. 5).
    """
    path = policy_file(run)
    state = load_checkpoint(path)
    config = SACConfig.from_dict({**state["config"], "max_episode_steps": steps}).nominal()
    env = make_config_env(config)
    try:
        actor = load_actor(path, env, config, state)
        u = env.unwrapped
        obs, info = env.reset(seed=seed)
        com, contacts, phase, power, vel, up = [info["com_state"]], [], [], [], [], []
        record = new_record()
        lay = u.symmetry.obs_layout
        done = False
        while not done:
            mean, _ = actor(torch.as_tensor(obs, dtype=torch.float32))
            obs, _, terminated, truncated, info = env.step(torch.tanh(mean).numpy())
            done = terminated or truncated
            parts = lay.split(obs)
            if "contacts" not in info:  # an env without the step-info contract: the observed contacts
                info = {**info, "contacts": parts["contacts"]}
            record_step(record, obs, info)
            com.append(info["com_state"])
            contacts.append(info["contacts"])
            r6 = parts["R_B"]  # the base rotation's first two columns: its up axis is their cross product
            up.append(float(np.cross(r6[:3], r6[3:])[2]))
            phase.append(float(np.arctan2(parts["phase"][1], parts["phase"][0])))
            power.append(info["power"])
            h = parts["h_G"] / u.robot.mass  # base-frame linear velocity and angular momentum / m
            vel.append(h)
        com = np.asarray(com)
        n = len(contacts)
        props = {"episode_length": float(n), "forward_speed": float(np.mean(com[1:, 3])),
                 "flight_fraction": float(np.mean(np.asarray(contacts).sum(axis=1) == 0)),  # no foot on the ground
                 "com_height": float(np.mean(com[1:, 2])), "com_height_std": float(np.std(com[1:, 2])),
                 "xdot_std": float(np.std(com[1:, 3])),
                 "upright_fraction": float(np.mean(np.asarray(up) > 0.5))}  # base up axis within 60° of vertical
        dist = float(np.sign(config.speed) * (com[-1, 0] - com[0, 0]))
        props["cost_of_transport"] = cost_of_transport(np.asarray(power), u.dt, u.robot.mass, dist)
        period = u.reference.gait.period
        if n >= period / u.dt + 20:  # at least 20 samples overlap at a lag of one SLIP period
            per = periodicity({"z": com[1:, 2], "xdot": com[1:, 3]}, u.dt, period)
            props.update({f"periodicity_{k}": v for k, v in per.items()})
        own = own_periodicity(com[1:, 2], u.dt) if n > 20 else None
        if own is not None:  # the CoM height's periodicity at its own period (the constant bound sets none)
            props["periodicity_own_z"], props["com_height_period"] = own
        metrics = episode_gait(record, env)
        if metrics is not None:
            props.update(_gait_props(metrics))
            if props["upright_fraction"] < 0.95:  # the feet say little then
                props["gait"] = "tumbling"
        profile = phase_binned(np.asarray(vel), np.mod(np.asarray(phase), 2 * np.pi))
        return {"properties": props, "profile": {k: v.tolist() for k, v in profile.items()},
                "version": GAIT_PROPERTIES_VERSION}
    finally:
        env.close()


STOP_LENGTH = 1000
"""The target of the time-to-run figures: a mean deterministic evaluation of this many steps."""


def _load_trial(run: Path) -> dict:
    """One run folder as the report reads it: config, variant, evaluations, episodes, eval.json, error."""
    config = json.loads((run / "config.json").read_text())
    trial = {"run": run, "config": config, "variant": tuple(config[k] for k in VARIANT_KEYS), "evals": eval_rows(run)}
    if (run / "metrics.csv").is_file():
        trial["episodes"] = episode_rows(run / "metrics.csv")
    if (run / "eval.json").is_file():
        trial["eval"] = json.loads((run / "eval.json").read_text())
    if (run / "error.txt").is_file():
        trial["error"] = (run / "error.txt").read_text().strip().splitlines()[-1]
    return trial


def included_runs(path: Path) -> list[Path]:
    """The training runs at ``path``: the folder itself when it holds a ``config.json`` (a
    ``symslip train`` or ``time_to_run`` run), else its subfolders that hold one."""
    path = Path(path)
    if (path / "config.json").is_file():
        return [path]
    runs = sorted(c.parent for c in path.glob("*/config.json")) if path.is_dir() else []
    if not runs:
        raise FileNotFoundError(f"--include {path}: neither a run folder (config.json) nor a folder of runs")
    return runs


def _load_trials(exp_dir: Path, include: tuple[Path, ...] = ()) -> list[dict]:
    """The trials of ``exp_dir/trials/*/`` and of the runs at each ``include`` path (marked
    ``included``); two runs of one trial (robot, speed, bound, symmetry, seed) are an error."""
    trials = [_load_trial(c.parent) for c in sorted((exp_dir / "trials").glob("*/config.json"))]
    trials += [{**_load_trial(run), "included": True} for path in include for run in included_runs(path)]
    seen: dict[tuple, Path] = {}
    for t in trials:
        key = (*t["variant"], t["config"]["seed"])
        if key in seen:
            raise ValueError(f"two runs of the trial {key}: {seen[key]} and {t['run']}")
        seen[key] = t["run"]
    return trials


def trial_summary(trial: dict, gait: dict | None, target: int = STOP_LENGTH) -> dict:
    """One trial as :mod:`symslip.analysis.claims` reads it: steps and wall-clock to the first mean
    evaluation of ``target`` steps (None: never), the training it had, its fresh-start evaluation
    (eval.json) and its gait properties ``gait`` (:func:`gait_properties`; {} when not measured)."""
    ev, config = trial["evals"], trial["config"]
    hit = np.flatnonzero(ev["length"] >= target)
    final = trial.get("eval", {})
    gait = gait or {}
    return {"robot": config["robot"], "speed": float(config["speed"]), "bound": config["bound"],
            "symmetry": config["symmetry"], "seed": int(config["seed"]), "run": str(trial["run"]),
            "steps_to": int(ev["step"][hit[0]]) if len(hit) else None,
            "wall_to": float(ev["wall_s"][hit[0]]) if len(hit) else None,
            "trained_steps": int(ev["step"][-1]) if len(ev["step"]) else None,
            "trained_wall_s": float(ev["wall_s"][-1]) if len(ev["step"]) else None,
            "best_eval_length": float(ev["length"].max()) if len(ev["length"]) else None,
            "eval_length": final.get("episode_length"), "forward_speed": final.get("forward_speed", gait.get("forward_speed")),
            "cost_of_transport": final.get("cost_of_transport", gait.get("cost_of_transport")), "gait": gait}


def _held(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """y sampled at ``grid`` as the last value at or before each point (NaN before the first x)."""
    if len(x) == 0:
        return np.full(len(grid), np.nan)
    idx = np.searchsorted(x, grid, side="right") - 1
    return np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan)


def _on_grid(ep: dict, key: str, grid: np.ndarray, window: int = 10) -> np.ndarray:
    """Running mean over ``window`` episodes, sampled (last value so far) at env-step ``grid``."""
    if len(ep["step"]) == 0:
        return np.full(len(grid), np.nan)
    vals = np.convolve(ep[key], np.ones(window) / window, mode="full")[: len(ep[key])]
    vals /= np.minimum(np.arange(1, len(vals) + 1), window) / window
    return _held(ep["step"], vals, grid)


def _label(variant: tuple) -> str:
    robot, speed, bound, sym = variant
    return f"{'with' if bound == 'slip' else 'without'}-SLIP, {sym}"


def _curves(trial: dict) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per Fig. 4 quantity: (env steps, wall-clock s, value). Training return: the running mean of
    10 episodes at each episode's end, its wall-clock interpolated between the evaluations' (eval.csv)."""
    ev, out = trial["evals"], {}
    if len(ev["step"]):
        out["eval length"] = (ev["step"], ev["wall_s"], ev["length"])
    ep = trial.get("episodes")
    if ep is not None and len(ep["step"]) and len(ev["step"]):
        wall = np.interp(ep["step"], np.r_[0.0, ev["step"]], np.r_[0.0, ev["wall_s"]])
        out["training return"] = (ep["step"], wall, _on_grid(ep, "return", ep["step"]))
    return out


def plot_curves_across_seeds(trials: list[dict], out: Path) -> list[Path]:
    """Fig. 4 per (robot, speed): training return (running mean of 10 episodes) and the deterministic
    evaluation length, against env steps and against wall-clock; per variant the mean and the
    min–max across its seeds. A seed that stopped (target reached or budget spent) holds its last
    value from then on, so the mean is over the same seeds throughout."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_variant = defaultdict(list)
    for t in trials:
        curves = _curves(t)
        if curves:
            by_variant[t["variant"]].append(curves)
    paths = []
    for robot, speed in sorted({v[:2] for v in by_variant}):
        fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
        variants = sorted(v for v in by_variant if v[:2] == (robot, speed))
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for colour, variant in zip(colours * 3, variants):
            runs = by_variant[variant]
            for row, key in enumerate(("training return", "eval length")):
                have = [r[key] for r in runs if key in r]
                if not have:
                    continue
                for col in range(2):  # 0: env steps, 1: wall-clock [min]
                    scale = 1.0 if col == 0 else 1 / 60
                    top = max(float(c[col][-1]) for c in have) * scale
                    grid = np.linspace(0.0, top, 300)
                    ys = np.array([_held(c[col] * scale, c[2], grid) for c in have])
                    held = np.array([np.where(grid > c[col][-1] * scale, c[2][-1], y) for c, y in zip(have, ys)])
                    ax = axes[row, col]
                    with warnings.catch_warnings():  # before a variant's first value every seed is NaN: a gap
                        warnings.simplefilter("ignore", RuntimeWarning)
                        mean, low, high = np.nanmean(held, 0), np.nanmin(held, 0), np.nanmax(held, 0)
                    ax.plot(grid, mean, color=colour, label=f"{_label(variant)} (n={len(have)})" if row == col == 0 else None)
                    ax.fill_between(grid, low, high, color=colour, alpha=0.15)
        for row, name in enumerate(("training return (10 episodes)", "deterministic eval length [steps]")):
            for col, x in enumerate(("env steps", "wall-clock [min]")):
                axes[row, col].set(xlabel=x, ylabel=name)
                axes[row, col].grid(alpha=0.3)
        for ax in axes[1]:
            ax.axhline(STOP_LENGTH, color="grey", lw=0.6, ls=":")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"{robot} at {speed:g} m/s: mean and min–max across seeds")
        fig.tight_layout()
        path = out / f"curves_{robot}_{speed:g}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def dots_with_mean(ax, columns: list[list[float]]) -> None:
    """One dot per value and a bar at the mean of each column's finite values, column i at x = i."""
    for i, values in enumerate(columns):
        vals = [v for v in values if np.isfinite(v)]
        ax.scatter(np.full(len(vals), i), vals, color="k", s=12, zorder=3)
        if vals:
            ax.bar(i, np.mean(vals), alpha=0.5)


def plot_cot(rows: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = sorted(rows)
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(variants)), 4))
    dots_with_mean(ax, [[p.get("cost_of_transport", np.nan) for p in rows[v]] for v in variants])
    ax.set_xticks(range(len(variants)), [f"{v[1]:g} m/s\n{_label(v).replace(', ', chr(10))}" for v in variants],
                  fontsize=7)
    ax.set_ylabel("cost of transport")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    path = out / "cost_of_transport.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_centroidal(profiles: dict, out: Path) -> Path:
    """Fig. 5: base-frame centroidal velocities over the gait phase, one line per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("ẋ", "ẏ", "ż", "k_x/m", "k_y/m", "k_z/m")
    fig, axes = plt.subplots(2, 3, figsize=(12, 5.5), sharex=True)
    for (variant, seed), prof in sorted(profiles.items()):
        mean = np.asarray(prof["mean"])
        for i, ax in enumerate(axes.ravel()):
            ax.plot(prof["phase"], mean[:, i], alpha=0.8, label=f"{variant[1]:g} m/s, {_label(variant)}, seed {seed}")
    for i, ax in enumerate(axes.ravel()):
        ax.set_title(names[i])
        ax.axvline(np.pi, color="k", lw=0.5)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("gait phase φ (flight < π < stance)")
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    path = out / "centroidal_velocities.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _range(values: list[float], fmt) -> str:
    """"median (min–max)" of ``values`` formatted by ``fmt``; "—" when empty."""
    return "—" if not values else f"{fmt(float(np.median(values)))} ({fmt(min(values))}–{fmt(max(values))})"


def _kilo(v: float) -> str:
    return f"{v / 1e3:.0f}k"


def _minutes(v: float) -> str:
    return f"{v / 60:.1f}"


def cell_table(rows: list[dict], target: int = STOP_LENGTH) -> list[str]:
    """Markdown lines: per (robot, speed) and variant, the seeds that reached a ``target``-step mean
    evaluation, env steps and wall-clock to it (median and range over those seeds), the longest
    training, gait class per seed, mean CoT and forward speed on fresh starts."""
    cells = defaultdict(list)
    for r in rows:
        cells[(r["robot"], r["speed"], r["bound"], r["symmetry"])].append(r)
    lines = [f"## Time to a {target}-step evaluation, per cell", "",
             f"| cell | variant | reached {target} | env steps to it | wall-clock to it [min] | longest training "
             "| gait per seed | CoT | forward speed [m/s] |", "|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(cells):
        rs = sorted(cells[key], key=lambda r: r["seed"])
        hit = [r for r in rs if r["steps_to"] is not None]
        cot = [r["cost_of_transport"] for r in rs if r["cost_of_transport"] is not None]
        speed = [r["forward_speed"] for r in rs if r["forward_speed"] is not None]
        trained = [r for r in rs if r["trained_steps"] is not None]
        longest = "—"
        if trained:
            most = max(trained, key=lambda r: r["trained_steps"])
            longest = f"{_kilo(most['trained_steps'])} / {_minutes(most['trained_wall_s'])} min"
        gaits = ", ".join(f"{r['seed']}: {r['gait'].get('gait', '—')}" for r in rs)
        lines.append(f"| {key[0]} {key[1]:g} | {_label(key)} | {len(hit)}/{len(rs)} "
                     f"| {_range([r['steps_to'] for r in hit], _kilo)} "
                     f"| {_range([r['wall_to'] for r in hit], _minutes)} | {longest} | {gaits} "
                     f"| {f'{np.mean(cot):.2f}' if cot else '—'} | {f'{np.mean(speed):.2f}' if speed else '—'} |")
    return lines


def budget_lines(budgets: list[dict]) -> list[str]:
    """Markdown lines: per cell, the env steps its variants compare at against its slowest SLIP-bound equivariant
    seed's env steps to the target (:func:`symslip.analysis.claims.budget_check`)."""
    lines = []
    for b in budgets:
        cell = f"{b['robot']} {b['speed']:g} m/s"
        at = "every trial reached the target" if not np.isfinite(b["horizon"]) else \
            f"the variants compare within {_kilo(b['horizon'])} env steps"
        if b["slowest_equivariant"] is None:
            lines.append(f"- {cell}: {at}; no SLIP equivariant seed reached the target.")
        elif b["ratio"] is None:
            lines.append(f"- {cell}: {at}; the slowest SLIP equivariant seed reached it at "
                         f"{_kilo(b['slowest_equivariant'])}.")
        else:
            lines.append(f"- {cell}: {at}, {b['ratio']:.1f}× the slowest SLIP equivariant seed's "
                         f"{_kilo(b['slowest_equivariant'])} to the target: "
                         + ("long enough." if b["enough"] else f"shorter than {BUDGET_FACTOR:g}×, so a variant "
                            "slower than the equivariant one may not have had the env steps to show it learns."))
    return lines


def claims_table(claims: list[dict], budgets: list[dict] = ()) -> list[str]:
    """Markdown lines: the cells' budgets (:func:`budget_lines`), then one row per claim of the paper, its
    verdict and the figures behind it."""
    return [CLAIMS_HEADING, "",
            "Thresholds and definitions: `symslip.analysis.claims` (medians count an unreached seed as never; "
            "sample complexity at equal env steps: the fewest any compared seed trained without reaching the "
            f"target; a budget is long enough at {BUDGET_FACTOR:g}× the slowest SLIP equivariant seed's env steps "
            "to the target).", ""] + (budget_lines(list(budgets)) + [""] if budgets else []) + \
        ["| claim | verdict | figures |", "|---|---|---|"] + \
        [f"| {c['claim']} | **{c['verdict']}** | {c['evidence']} |" for c in claims]


CLAIMS_HEADING = "## The paper's claims, checked"


def remark_claims(exp_dir: Path) -> Path:
    """Check the claims again on a report's ``trials.json`` (no trial folders needed: a committed cell's
    light copy): rewrite ``claims.json`` and the claims section of ``report/README.md``; returns the page."""
    out = Path(exp_dir) / "report"
    if not (out / "trials.json").is_file():
        raise FileNotFoundError(f"{out / 'trials.json'} not found: run `symslip report {exp_dir}` first")
    rows = json.loads((out / "trials.json").read_text())
    claims = check_claims(rows)
    page = out / "README.md"
    text = page.read_text()
    head, found, _ = text.partition(CLAIMS_HEADING)
    if not found:
        raise ValueError(f"{page} has no section {CLAIMS_HEADING!r}")
    page.write_text(head + "\n".join(claims_table(claims, budget_check(rows))) + "\n")
    (out / "claims.json").write_text(json.dumps(claims, indent=2))
    return page


def make_report(exp_dir: Path, steps: int = 1000, include: tuple[Path, ...] = ()) -> Path:
    """Write figures and ``report/README.md`` for an experiment folder, its trials and the runs at
    each ``include`` path (runs committed elsewhere whose configuration matches a grid trial's, e.g.
    a time-to-run seed); returns the page."""
    from tqdm import tqdm

    exp_dir = Path(exp_dir)
    trials = _load_trials(exp_dir, include)
    if not trials:
        raise FileNotFoundError(f"{exp_dir} has no trials/*/config.json: is it an experiment folder?")
    out = exp_dir / "report"
    out.mkdir(exist_ok=True)
    figures = plot_curves_across_seeds(trials, out)
    props, profiles, rows = defaultdict(list), {}, []
    for t in tqdm(trials, desc="gait analysis"):
        if "error" in t:
            continue
        try:
            g = gait_properties(t["run"], steps=steps)
        except FileNotFoundError:
            g = None
        rows.append(trial_summary(t, g["properties"] if g else None))
        if g is None:
            continue
        props[t["variant"]].append({**g["properties"], **{k: t["eval"][k] for k in ("return",) if "eval" in t}})
        if t["config"]["bound"] == "slip":
            profiles[(t["variant"], t["config"]["seed"])] = g["profile"]
    if props:
        figures.append(plot_cot(props, out))
    if profiles:
        figures.append(plot_centroidal(profiles, out))
    stats = {_label(v) + f" @ {v[1]:g} m/s": across_seeds([{k: x for k, x in p.items() if isinstance(x, float)}
                                                           for p in ps]) for v, ps in props.items()}
    (out / "gait_properties.json").write_text(json.dumps(
        {"per_seed": {_label(v) + f" @ {v[1]:g} m/s": ps for v, ps in props.items()}, "across_seeds": stats},
        indent=2, default=float))
    lines = [f"# Experiment report: {exp_dir.name}", "",
             f"{len(trials)} trials; {sum('error' in t for t in trials)} failed.", ""]
    failed = [t for t in trials if "error" in t]
    if failed:
        lines += ["## Failed trials", ""] + [f"- `{t['run'].name}`: {t['error']}" for t in failed] + [""]
    included = [t for t in trials if t.get("included")]
    if included:
        lines += ["## Included runs (trained outside this folder)", "",
                  "Their wall-clock was spent on their own machine state (see their folders' READMEs).", ""]
        lines += [f"- {_label(t['variant'])} @ {t['variant'][1]:g} m/s, seed {t['config']['seed']}: "
                  f"`{os.path.relpath(t['run'], out)}`" for t in included] + [""]
    lines += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures] + [""]
    keys = ("episode_length", "forward_speed", "cost_of_transport", "periodicity_z", "periodicity_xdot")
    lines += ["## Gait properties (mean ± std across seeds; std measures the seed-to-seed variance)", "",
              "| variant | n | " + " | ".join(keys) + " | gaits |", "|---|---|" + "---|" * (len(keys) + 1)]
    for v, ps in sorted(props.items()):
        s = stats[_label(v) + f" @ {v[1]:g} m/s"]
        cells = [f"{s[k]['mean']:.3g} ± {s[k]['std']:.2g}" if k in s else "–" for k in keys]
        gaits = ", ".join(sorted({p.get("gait", "–") for p in ps}))
        lines.append(f"| {v[1]:g} m/s {_label(v)} | {len(ps)} | " + " | ".join(cells) + f" | {gaits} |")
    lines += ["", "–: not measurable — periodicity needs an evaluation episode longer than one SLIP period plus "
              f"20 control steps, the gait class one of {GAIT_MIN_STEPS} steps (its first {GAIT_WARMUP_STEPS} "
              "are dropped).", "",
              "Per-seed values: `gait_properties.json`.", ""]
    claims = check_claims(rows)
    lines += cell_table(rows) + [""] + claims_table(claims, budget_check(rows))
    (out / "trials.json").write_text(json.dumps(rows, indent=2, default=float))
    (out / "claims.json").write_text(json.dumps(claims, indent=2))
    page = out / "README.md"
    page.write_text("\n".join(lines) + "\n")
    return page
