"""How a policy's training episodes end after a backward push: the policy's own training env (the SLIP
bound, the contact rules, the push's grace, widening and re-phasing as its config has them, or the grace as given), a change of the base
velocity of −0.3 m/s along x at control step 300 plus a random phase of the SLIP cycle (as `symslip
robustness` pushes), deterministic actions, and the reason each episode ends.

    .venv/bin/python experiments/results/robustness/robust_preset/push_ends.py RUN [--grace S] [--rules]
"""
import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from symslip.analysis.evaluate import end_reason
from symslip.analysis.robustness import load_policy
from symslip.sac import SACConfig, make_config_env


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run")
    p.add_argument("--grace", type=float, default=None, help="the push's grace [s] (default: the run's)")
    p.add_argument("--rules", action="store_true", help="the grace also excuses the contact rules (default: the run's)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--push", type=float, default=-0.3, help="the change of the base's forward velocity [m/s]")
    args = p.parse_args()
    policy = load_policy(args.run)
    trained = json.loads((Path(args.run) / "config.json").read_text())
    fields = {**policy.config.to_dict(), "randomise_push": 0.01,  # a push term for its grace; its own pushes replaced
              "randomise_push_grace_s": trained.get("randomise_push_grace_s", 0.0) if args.grace is None else args.grace,
              "randomise_push_grace_rules": args.rules or trained.get("randomise_push_grace_rules", False),
              "randomise_push_widen": trained.get("randomise_push_widen", 0.0),
              "randomise_push_rephase": trained.get("randomise_push_rephase", False)}
    env = make_config_env(SACConfig.from_dict(fields))
    ends: Counter = Counter()
    u = env.unwrapped
    cycle = max(1, int(round(u.reference.gait.period / u.dt)))
    for k in range(args.episodes):
        obs, _ = env.reset(seed=1000 + k)
        at = 300 + int(np.random.default_rng(k).integers(cycle))
        u.randomisers["randomise_push"].pushes = {at: np.array([args.push, 0.0, 0.0])}
        for t in range(u.config.max_episode_steps):
            obs, _, term, trunc, info = env.step(policy.act(obs))
            if term or trunc:
                break
        why, after = end_reason(term, info), t - at
        ends[why if why == "time limit" else f"{why}, before the push" if after < 0 else
             f"{why}, {50 * (after // 50)}–{50 * (after // 50) + 49} steps after the push"] += 1
    print(f"{args.run}: grace {fields['randomise_push_grace_s']:g} s{' (contact rules too)' if fields['randomise_push_grace_rules'] else ''}, "
          f"push {args.push:+g} m/s at step 300 + a random phase, {args.episodes} episodes")
    for why, n in sorted(ends.items(), key=lambda kv: -kv[1]):
        print(f"  {n:3d}  {why}")


if __name__ == "__main__":
    main()
