"""Robustness of trained policies under the perturbations of :mod:`symslip.analysis.perturbations`.

Every policy is played deterministically (action tanh(μ(s))) from the starts ``episode_seed(seed,
k)``, first unperturbed, then under each (perturbation, magnitude), in an env whose SLIP, stance and
flight bounds are switched off so that only a fall ends an episode (:func:`~symslip.analysis.
perturbations.fallen`: base below half the leg length above the ground, or roll or pitch beyond
0.8 rad). Per episode: ``survived`` (no fall in the policy's ``max_episode_steps``), beside it
``inside_bound`` (it survived and the CoM stayed inside the policy's own SLIP bound, at its ε, all episode),
``speed_error`` (mean CoM ẋ minus the target from the perturbation's onset to the end) and
``gait_kept`` (it survived and :func:`symslip.analysis.gait.gait_metrics`' class from the onset on,
or from the gait warm-up if later, is the unperturbed episode's from the same start), ``fell_by`` (the
fall's criterion: height, pitch or roll) and ``peak_pitch`` / ``peak_roll`` (the base's largest |pitch|
and |roll| from the onset on).
"""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from symslip.analysis.gait import GAIT_MIN_STEPS, GAIT_WARMUP_STEPS, gait_metrics
from symslip.analysis.perturbations import (FALL_CAUSES, PERTURBATIONS, PUSH_STEP, Perturbed, base_pose,
                                            fall_cause, make_perturbation, simulation)

BOUNDS_OFF_EPSILON = 1e9
"""The SLIP bound's ε in the robustness env: wide enough never to end an episode."""
NOMINAL = "none"
"""The perturbation name of the unperturbed episodes."""


@dataclass(frozen=True)
class Policy:
    """A deterministic policy (observation → action in [−1, 1]) with the config it was trained on."""

    label: str
    act: Callable[[np.ndarray], np.ndarray]
    config: object  # SACConfig


def load_policy(run: Path, label: str | None = None) -> Policy:
    """A run folder's (or .pt file's) actor as a :class:`Policy`."""
    import torch

    from symslip.analysis.evaluate import load_actor, policy_file
    from symslip.sac import SACConfig, load_checkpoint, make_config_env

    path = policy_file(Path(run))
    state = load_checkpoint(path)
    config = SACConfig.from_dict(state["config"]).nominal()  # perturbations act on the nominal model
    env = make_config_env(config)
    try:
        actor = load_actor(path, env, config, state)
    finally:
        env.close()

    @torch.no_grad()
    def act(obs: np.ndarray) -> np.ndarray:
        return torch.tanh(actor(torch.as_tensor(obs, dtype=torch.float32))[0]).numpy()

    return Policy(label or (path.parent.name if path.name == "policy.pt" else path.stem), act, config)


def expand_runs(paths: list[Path]) -> list[Path]:
    """Run folders or .pt files as given; a folder without a policy.pt whose subfolders have one stands for them."""
    runs = []
    for p in map(Path, paths):
        subs = sorted(d for d in p.iterdir() if (d / "policy.pt").is_file()) if p.is_dir() else []
        runs += subs if p.is_dir() and not (p / "policy.pt").is_file() and subs else [p]
    return runs


def robustness_env(config, max_episode_steps: int | None = None, env_fn: Callable | None = None):
    """The policy's env with its SLIP, stance and flight bounds off (only a fall ends an episode);
    ``env_fn``: the env factory (default :func:`symslip.sac.trainer.make_config_env`, PyBullet)."""
    from symslip.sac import SACConfig, make_config_env

    fields = {**config.nominal().to_dict(), "epsilon": BOUNDS_OFF_EPSILON, "stance_bound": False, "flight_bound": False,
              "pitch_bound": 0.0}
    if max_episode_steps is not None:
        fields["max_episode_steps"] = int(max_episode_steps)
    return (env_fn or make_config_env)(SACConfig.from_dict(fields))


def field_ranges(env, observations: np.ndarray) -> np.ndarray:
    """Per observation entry: the range (max − min) of its field over ``observations`` (T × d), pooled
    over the field's entries (the scale of ``obs_noise``); 1 where a field is constant."""
    obs = np.asarray(observations, dtype=np.float64)
    scale = np.ones(obs.shape[1])
    for sl in env.unwrapped.layout.slices.values():
        r = float(obs[:, sl].max() - obs[:, sl].min())
        scale[sl] = r if r > 0 else 1.0
    return scale


def _start_step(reference, state: np.ndarray) -> int:
    """The reference step whose state a reset reported (``info["reference_state"]``)."""
    return int(np.flatnonzero(np.all(reference.state == np.asarray(state), axis=1))[0])


def rollout(policy: Policy, env, seed: int, slip_bound) -> dict:
    """One episode from ``reset(seed=seed)``; ``env``: a :func:`robustness_env`, perhaps :class:`Perturbed`."""
    u = env.unwrapped
    sim = simulation(env)
    obs, info = env.reset(seed=seed)
    step = _start_step(u.reference, info["reference_state"])
    observations, contacts, xdot, tilt = [], [], [], []
    onset, left_bound, fell, t = None, None, False, 0
    done = False
    while not done:
        observations.append(obs)
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        step, t = step + 1, t + 1
        pose = base_pose(sim)
        cause = fall_cause(sim, info.get("ground_height", 0.0), pose)
        fell = cause is not None
        contacts.append(np.asarray(info["contacts"], dtype=float))
        xdot.append(float(info["com_state"][3]))
        tilt.append(np.abs(pose[1][:2]))
        if onset is None and info.get("perturbed", False):
            onset = t - 1
        if left_bound is None and not slip_bound.check(info["com_state"], step).inside:
            left_bound = t - 1
        done = terminated or truncated or fell
    start = 0 if onset is None else onset
    gait_from = max(start, GAIT_WARMUP_STEPS)
    gait = None
    if t - gait_from >= GAIT_MIN_STEPS - GAIT_WARMUP_STEPS:
        gait = gait_metrics(np.asarray(contacts)[gait_from:], u.dt, tuple(u.robot.feet))["gait"]
    roll, pitch = np.max(tilt[start:], axis=0) if t > start else (None, None)
    return {"seed": int(seed), "length": t, "survived": not fell, "fell_at": t - 1 if fell else None,
            "fell_by": cause, "peak_pitch": None if pitch is None else float(pitch),
            "peak_roll": None if roll is None else float(roll),
            "inside_bound": left_bound is None and not fell, "left_bound_at": left_bound, "onset": onset,
            "speed_error": float(np.mean(xdot[start:]) - u.config.speed) if t > start else None,
            "gait": gait, "observations": np.asarray(observations)}


def _summary(episodes: list[dict]) -> dict:
    n = len(episodes)
    errors = [e["speed_error"] for e in episodes if e["survived"] and e["speed_error"] is not None]
    kept = [e["gait_kept"] for e in episodes]
    return {"episodes": n, "survived": sum(e["survived"] for e in episodes),
            "inside_bound": sum(e["inside_bound"] for e in episodes),
            "survival": sum(e["survived"] for e in episodes) / n,
            "speed_error": float(np.mean(errors)) if errors else None,
            "gait_kept": sum(bool(k) for k in kept), "mean_length": float(np.mean([e["length"] for e in episodes])),
            **{f"fell_by_{c}": sum(e["fell_by"] == c for e in episodes) for c in FALL_CAUSES},
            "peak_pitch": _median([e["peak_pitch"] for e in episodes])}


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def measure(policy: Policy, points: list[tuple[str, float]], episodes: int, seed: int,
            max_episode_steps: int | None = None, **options) -> list[dict]:
    """Rows (one per point, the unperturbed one first) of :func:`_summary` plus the per-episode results,
    for ``policy`` under each (perturbation, magnitude); ``options``: see
    :func:`~symslip.analysis.perturbations.make_perturbation`."""
    from symslip.sac import episode_seed
    from symslip.slip import make_bound

    seeds = [episode_seed(seed, k) for k in range(episodes)]
    env = robustness_env(policy.config, max_episode_steps)
    try:
        bound = make_bound(policy.config.bound, env.unwrapped.reference, policy.config.epsilon)
        nominal = [rollout(policy, env, s, bound) for s in seeds]
        scale = field_ranges(env, np.concatenate([e["observations"] for e in nominal]))
    finally:
        env.close()
    for e in nominal:
        e["gait_kept"] = e["survived"] and e["gait"] is not None
    rows = [_row(policy, NOMINAL, 0.0, nominal)]
    for name, magnitude in points:
        env = Perturbed(robustness_env(policy.config, max_episode_steps),
                        make_perturbation(name, magnitude, scale=scale, **options), seed=seed)
        try:
            bound = make_bound(policy.config.bound, env.unwrapped.reference, policy.config.epsilon)
            perturbed = [rollout(policy, env, s, bound) for s in seeds]
        finally:
            env.close()
        for e, n in zip(perturbed, nominal):
            e["gait_kept"] = e["survived"] and e["gait"] is not None and e["gait"] == n["gait"]
        rows.append(_row(policy, name, magnitude, perturbed))
    return rows


def _row(policy: Policy, name: str, magnitude: float, episodes: list[dict]) -> dict:
    per_episode = [{k: v for k, v in e.items() if k != "observations"} for e in episodes]
    return {"policy": policy.label, "perturbation": name, "magnitude": magnitude, **_summary(episodes),
            "per_episode": per_episode}


CSV_FIELDS = ("policy", "perturbation", "magnitude", "episodes", "survived", "inside_bound", "survival",
              "speed_error", "gait_kept", "mean_length", "fell_by_height", "fell_by_pitch", "fell_by_roll",
              "peak_pitch")


def write_tables(rows: list[dict], out: Path, meta: dict) -> tuple[Path, Path]:
    """robustness.json (``meta``, every row with its episodes) and robustness.csv (the summaries)."""
    out.mkdir(parents=True, exist_ok=True)
    js, cs = out / "robustness.json", out / "robustness.csv"
    js.write_text(json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    with cs.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items() if k in CSV_FIELDS})
    return js, cs


def plot_survival(rows: list[dict], path: Path, title: str = "") -> Path:
    """Survival against magnitude, one panel per perturbation, one line per policy (their mean in
    black); each panel's nominal point is the unperturbed episodes at the perturbation's nominal value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["perturbation"] for r in rows if r["perturbation"] != NOMINAL))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    legend_w = 0.6 + 0.055 * max(len(str(p)) for p in [*policies, "mean"])  # inches for the legend at fontsize 7
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(3.6 * max(1, len(names)) + legend_w, 3.2), squeeze=False)
    for ax, name in zip(axes[0], names):
        cls = PERTURBATIONS[name]
        curves = []
        for p in policies:
            pts = {r["magnitude"]: r["survival"] for r in rows if r["policy"] == p and r["perturbation"] == name}
            pts.update({cls.nominal: r["survival"] for r in rows if r["policy"] == p and r["perturbation"] == NOMINAL})
            xs = sorted(pts)
            curves.append([pts[x] for x in xs])
            ax.plot(xs, curves[-1], "o-", alpha=0.45, label=p)
        ax.plot(xs, np.mean(curves, axis=0), "k-", lw=2.5, label="mean")
        ax.set(xlabel=f"{name} [{cls.unit}]", ylim=(-0.03, 1.03))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("survival (episodes without a fall)")
    fig.legend(*axes[0][0].get_legend_handles_labels(), fontsize=7, loc="center right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - legend_w / fig.get_figwidth(), 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_robustness(runs: list[Path], perturb: list[tuple[str, list[float]]], episodes: int, seed: int,
                   out: Path, max_episode_steps: int | None = None, **options) -> dict:
    """:func:`measure` for every policy in ``runs`` (:func:`expand_runs`); writes the tables and the
    survival figure to ``out`` and returns ``{"rows": ..., "json", "csv", "figure"}``."""
    if episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {episodes}")
    points = [(name, m) for name, mags in perturb for m in mags]
    for name, m in points:  # every magnitude checked before any rollout
        make_perturbation(name, m, scale=np.ones(1), **options)
    rows, titles = [], []
    for run in expand_runs(runs):
        run = Path(run)
        policy = load_policy(run, label=f"{run.resolve().parent.name}/{run.name}")
        titles.append(f"{policy.config.robot} at {policy.config.speed:g} m/s")
        rows += measure(policy, points, episodes, seed, max_episode_steps, **options)
    meta = {"runs": [str(r) for r in expand_runs(runs)], "episodes": episodes, "seed": seed,
            "max_episode_steps": max_episode_steps, "options": {k: v for k, v in options.items() if v is not None},
            "push_step_default": PUSH_STEP}
    js, cs = write_tables(rows, Path(out), meta)
    fig = plot_survival(rows, Path(out) / "survival.png",
                        f"{', '.join(dict.fromkeys(titles))}: {episodes} episodes per policy and point, seed {seed}")
    return {"rows": rows, "json": str(js), "csv": str(cs), "figure": str(fig)}
