"""Control steps per second of the locomotion envs under random actions, on one core,
printed beside the raw PyBullet stepping rate (same substeps, no observation) in the same run.

    .venv/bin/python benchmarks/env_steps.py [--steps 3000]
"""
import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from symslip.envs import make_env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    print(f"{'robot':6} {'env steps/s':>12} {'raw PyBullet steps/s':>22} {'env/raw':>8}")
    for robot, speed in (("bolt", 1.05), ("solo", 0.60)):
        env = make_env(robot, speed=speed, bound="slip")
        rng = np.random.default_rng(0)
        n = env.action_space.shape[0]
        actions = rng.uniform(-1, 1, (args.steps, n)).astype(np.float32)
        env.reset(seed=0)
        t = time.perf_counter()
        for a in actions:
            *_, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        env_rate = args.steps / (time.perf_counter() - t)
        sim, substeps = env.unwrapped.sim, env.unwrapped.config.substeps
        torque = np.zeros(n)
        t = time.perf_counter()
        for _ in range(args.steps):
            sim.step(torque, substeps)
        raw_rate = args.steps / (time.perf_counter() - t)
        print(f"{robot:6} {env_rate:12.0f} {raw_rate:22.0f} {env_rate / raw_rate:8.2f}")
        env.close()


if __name__ == "__main__":
    main()
