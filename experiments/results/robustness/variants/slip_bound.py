"""The constant-bound policies' unperturbed episodes checked against a SLIP bound (ε = 0.75) around their
env's own SLIP reference, from the starts `symslip robustness` used: <robot>/slip_bound.json, policy label
→ steps inside that bound per episode (up to leaving it, a fall or the end).

    .venv/bin/python experiments/results/robustness/variants/slip_bound.py /tmp/robust_variants
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from symslip.analysis.robustness import expand_runs, load_policy, robustness_env, rollout
from symslip.sac import episode_seed
from symslip.seeds import TEST_SEED
from symslip.slip import make_bound

HERE = Path(__file__).resolve().parent
EPSILON = 0.75
EPISODES = 20


def main(policies: Path) -> None:
    for robot in ("bolt_1.05", "solo_0.96"):
        out = {}
        for run in expand_runs(sorted((policies / robot).glob("const_*"))):
            policy = load_policy(run, label=f"{run.parent.name}/{run.name}")
            env = robustness_env(policy.config)
            try:
                bound = make_bound("slip", env.unwrapped.reference, EPSILON)
                eps = [rollout(policy, env, episode_seed(TEST_SEED, k), bound) for k in range(EPISODES)]
            finally:
                env.close()
            out[policy.label] = [e["left_bound_at"] if e["left_bound_at"] is not None else e["length"] for e in eps]
            print(policy.label, out[policy.label], flush=True)
        (HERE / robot / "slip_bound.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
