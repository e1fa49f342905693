"""torch.compile of the SAC update: eager vs compiled ``sac_update`` (plain MLPs, Bolt's dims,
2×256, batch 256, one torch thread), timed round-robin in one run; compile time reported apart.

    python benchmarks/compile_update.py [--rounds 20] [--updates 10]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from symslip import load_robot, robot_symmetry
from symslip.sac import Replay, SACAgent, make_networks, sac_update
from timing import interleaved_times


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--updates", type=int, default=10)
    args = p.parse_args()
    torch.set_num_threads(1)
    sym = robot_symmetry(load_robot("bolt"))
    n, m = sym.obs_layout.size, sym.action_layout.size
    buffer = Replay(10_000, 256, seed=0)
    rng = np.random.default_rng(0)
    buffer.add_batch(rng.normal(size=(5000, n)), rng.uniform(-1, 1, (5000, m)), rng.uniform(size=5000),
                     rng.normal(size=(5000, n)), rng.uniform(size=5000) < 0.01)
    agents = {name: SACAgent(*make_networks(sym, False, (256, 256))) for name in ("eager", "compiled")}
    compiled = torch.compile(sac_update)
    fns = {"eager": lambda: sac_update(agents["eager"], buffer.sample(), 0.995, 0.005, -6.0),
           "compiled": lambda: compiled(agents["compiled"], buffer.sample(), 0.995, 0.005, -6.0)}
    t = time.perf_counter()
    for _ in range(3):
        fns["compiled"]()
    compile_s = time.perf_counter() - t
    for _ in range(3):
        fns["eager"]()
    times = interleaved_times(fns, args.rounds, args.updates)
    eager, comp = (statistics.median(times[k]) for k in ("eager", "compiled"))
    print(f"SAC update, plain 2x256, batch 256, 1 thread: eager {1e3 * eager:.2f} ms, torch.compile "
          f"{1e3 * comp:.2f} ms ({comp / eager:.2f}x eager), first compiled calls {compile_s:.0f} s")


if __name__ == "__main__":
    main()
