"""Experiment report: training curves across seeds (Fig. 4), cost of transport per variant, gait
properties and their spread across seeds, centroidal velocities over the gait cycle (Fig. 5).

``symslip report EXPERIMENT_DIR`` reads ``EXPERIMENT_DIR/trials/*/`` (ordinary ``symslip train``
folders) and writes ``EXPERIMENT_DIR/report/`` with PNG figures and ``README.md`` linking them.
"""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from symslip.analysis.curves import episode_rows
from symslip.analysis.evaluate import episode_gait, load_actor, new_record, policy_file, record_step
from symslip.analysis.gait import (GAIT_MIN_STEPS, GAIT_WARMUP_STEPS, across_seeds, cost_of_transport, periodicity,
                                   phase_binned)
from symslip.sac.checkpoint import load_checkpoint
from symslip.sac.config import SACConfig
from symslip.sac.trainer import EVAL_SEED, make_config_env

VARIANT_KEYS = ("robot", "speed", "bound", "symmetry")


GAIT_PROPERTIES_VERSION = 2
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
    forward velocity at the SLIP period when the episode lasts one period + 20 steps) and, when it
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
    config = SACConfig.from_dict({**state["config"], "max_episode_steps": steps})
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


def _load_trials(exp_dir: Path) -> list[dict]:
    trials = []
    for cfg in sorted((exp_dir / "trials").glob("*/config.json")):
        run = cfg.parent
        config = json.loads(cfg.read_text())
        trial = {"run": run, "config": config, "variant": tuple(config[k] for k in VARIANT_KEYS)}
        if (run / "metrics.csv").is_file():
            trial["episodes"] = episode_rows(run / "metrics.csv")
        if (run / "eval.json").is_file():
            trial["eval"] = json.loads((run / "eval.json").read_text())
        if (run / "error.txt").is_file():
            trial["error"] = (run / "error.txt").read_text().strip().splitlines()[-1]
        trials.append(trial)
    return trials


def _on_grid(ep: dict, key: str, grid: np.ndarray, window: int = 10) -> np.ndarray:
    """Running mean over ``window`` episodes, sampled (last value so far) at env-step ``grid``."""
    if len(ep["step"]) == 0:
        return np.full(len(grid), np.nan)
    vals = np.convolve(ep[key], np.ones(window) / window, mode="full")[: len(ep[key])]
    vals /= np.minimum(np.arange(1, len(vals) + 1), window) / window
    idx = np.searchsorted(ep["step"], grid, side="right") - 1
    return np.where(idx >= 0, vals[np.clip(idx, 0, None)], np.nan)


def _label(variant: tuple) -> str:
    robot, speed, bound, sym = variant
    return f"{'with' if bound == 'slip' else 'without'}-SLIP, {sym}"


def plot_curves_across_seeds(trials: list[dict], out: Path) -> list[Path]:
    """Fig. 4: episode return and length, mean and min/max across seeds, per speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_variant = defaultdict(list)
    for t in trials:
        if "episodes" in t:
            by_variant[t["variant"]].append(t["episodes"])
    paths = []
    for robot, speed in sorted({v[:2] for v in by_variant}):
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
        for variant in sorted(v for v in by_variant if v[:2] == (robot, speed)):
            runs = by_variant[variant]
            top = max(float(e["step"][-1]) for e in runs if len(e["step"]))
            grid = np.linspace(0, top, 200)
            for ax, key in zip(axes, ("return", "length")):
                ys = np.array([_on_grid(e, key, grid) for e in runs])
                line, = ax.plot(grid, np.nanmean(ys, 0), label=f"{_label(variant)} (n={len(runs)})")
                ax.fill_between(grid, np.nanmin(ys, 0), np.nanmax(ys, 0), color=line.get_color(), alpha=0.2)
        for ax, key in zip(axes, ("episode return", "episode length [steps]")):
            ax.set_xlabel("env steps")
            ax.set_ylabel(key)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{robot} at {speed:g} m/s: mean and min/max across seeds")
        fig.tight_layout()
        path = out / f"curves_{robot}_{speed:g}.png"
        fig.savefig(path, dpi=120)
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


def make_report(exp_dir: Path, steps: int = 1000) -> Path:
    """Write figures and ``report/README.md`` for an experiment folder; returns the page."""
    from tqdm import tqdm

    exp_dir = Path(exp_dir)
    trials = _load_trials(exp_dir)
    if not trials:
        raise FileNotFoundError(f"{exp_dir} has no trials/*/config.json: is it an experiment folder?")
    out = exp_dir / "report"
    out.mkdir(exist_ok=True)
    figures = plot_curves_across_seeds(trials, out)
    props, profiles = defaultdict(list), {}
    for t in tqdm(trials, desc="gait analysis"):
        if "error" in t:
            continue
        try:
            g = gait_properties(t["run"], steps=steps)
        except FileNotFoundError:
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
              "Per-seed values: `gait_properties.json`."]
    page = out / "README.md"
    page.write_text("\n".join(lines) + "\n")
    return page
