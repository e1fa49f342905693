"""Is a learned gait an attractor? Start trained policies off the symmetric subspace and see which
gait they settle into (issue "The paper's gaits", item 2).

For every run folder given, each start ``env.reset(seed=TEST_SEED + k)`` is perturbed by opposite hip
offsets on the two alternating stance sets of the robot card (Bolt: the left hip flexed by +δ, the
right by −δ; Solo: the diagonal pairs), δ ∈ ``--offsets``, and the policy is played deterministically
(tanh μ) and stochastically (tanh(μ + σ ε)). The gait instrument (:func:`symslip.analysis.gait.gait_metrics`)
classifies the contacts after the first ``--settle`` steps:

    .venv/bin/python experiments/gait_diagnosis.py experiments/results/levers/leg_reward/solo_0.96_leg0/seed1 \\
        --out runs/solo_perturbation.json

Writes a JSON list (run, δ, mode, episode, length, gait class, alternation / pair correlations) and
prints a table.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from symslip.analysis.evaluate import TEST_SEED, load_actor, new_record, policy_file, record_step
from symslip.analysis.gait import gait_metrics
from symslip.robots.legs import legs_of
from symslip.sac.checkpoint import load_checkpoint
from symslip.sac.config import SACConfig
from symslip.sac.trainer import episode_seed, make_config_env


def hip_offsets(robot, delta: float) -> np.ndarray:
    """+δ on the hip-flexion (HFE) joints of the card's first alternating stance set, −δ on the other's."""
    if robot.alternating_stances is None:
        raise ValueError(f"{robot.name}: the robot card names no alternating_stances")
    dq = np.zeros(robot.n_joints)
    for sign, feet in zip((1.0, -1.0), robot.alternating_stances):
        for foot in feet:
            leg = foot.split("_")[0]
            dq[robot.joint_names.index(f"{leg}_HFE")] = sign * delta
    return dq


@torch.no_grad()
def rollout(env, actor, seed: int, dq: np.ndarray, stochastic: bool, rng: np.random.Generator) -> dict:
    """One episode from the perturbed start; contacts, forces and the reference force per step."""
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    q, v = u.sim.get_state()
    q[7:] += dq
    u.sim.set_state(q, v)
    obs, _ = u._observe(q, v, u.sim.contacts(), u._step)
    record, done = new_record(), False
    while not done:
        mean, log_std = actor(torch.as_tensor(obs))
        pre = mean + (log_std.exp() * torch.as_tensor(rng.standard_normal(mean.shape), dtype=mean.dtype)
                      if stochastic else 0.0)
        obs, _, terminated, truncated, info = env.step(torch.tanh(pre).numpy())
        done = terminated or truncated
        record_step(record, obs, info)
    return {"contacts": np.asarray(record["contacts"]), "forces": np.asarray(record["forces"]),
            "ref": np.asarray(record["reference_fz"])}


def diagnose(run: Path, offsets: list[float], episodes: int, settle: int) -> list[dict]:
    path = run / "best_policy.pt" if (run / "best_policy.pt").is_file() else policy_file(run)
    state = load_checkpoint(path)
    config = SACConfig.from_dict(state["config"])
    env = make_config_env(config)
    try:
        u = env.unwrapped
        actor = load_actor(path, env, config, state)
        rows, rng = [], np.random.default_rng(0)
        for delta in offsets:
            for mode in ("deterministic", "stochastic"):
                for k in range(episodes):
                    r = rollout(env, actor, episode_seed(TEST_SEED, k), hip_offsets(u.robot, delta),
                                mode == "stochastic", rng)
                    row = {"run": str(run), "delta": delta, "mode": mode, "episode": k, "length": len(r["contacts"])}
                    if len(r["contacts"]) > settle + 100:
                        m = gait_metrics(r["contacts"][settle:], u.dt, legs_of(u.robot), forces=r["forces"][settle:],
                                         reference_force_z=r["ref"][settle:], n_stance_legs=u.robot.n_stance_legs,
                                         mass=u.robot.mass)
                        row.update({key: m[key] for key in m if not isinstance(m[key], (list, dict))})
                    else:
                        row["gait"] = "too short"
                    rows.append(row)
        return rows
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--offsets", type=float, nargs="+", default=[0.0, 0.3, 0.6], help="hip offsets δ [rad]")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--settle", type=int, default=100, help="steps dropped before classifying")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    rows = [row for run in args.runs for row in diagnose(run, args.offsets, args.episodes, args.settle)]
    keys = ("delta", "mode", "episode", "length", "gait")
    for row in rows:
        extra = {k: round(v, 2) for k, v in row.items() if k not in (*keys, "run") and isinstance(v, float)}
        print(Path(row["run"]).name, *(row[k] for k in keys), extra)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
