"""torch.compile of the SAC update: eager vs compiled ``sac_update`` (plain MLPs, Bolt's dims,
2×256, batch 256, one torch thread), timed round-robin in one run; compile time reported apart.
Two ways to compile: the whole update function (graph breaks at every backward and optimizer step),
and only the networks (actor, critics, targets: each forward one graph, its backward compiled by
AOTAutograd, ``dynamic=False``), the update itself eager; the latter for the ``default`` preset's
equivariant nets too.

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
    compiled = torch.compile(sac_update)
    fns, compile_s = {}, {}
    for equivariant in (False, True):
        tag = "equivariant LayerNorm" if equivariant else "plain"
        norm = "layer" if equivariant else "none"
        nets = {name: SACAgent(*make_networks(sym, equivariant, (256, 256), norm)) for name in ("eager", "whole", "nets")}
        for name in ("actor", "critics", "targets"):
            setattr(nets["nets"], name, torch.compile(getattr(nets["nets"], name), dynamic=False))
        fns[f"{tag}: eager"] = lambda a=nets["eager"]: sac_update(a, buffer.sample(), 0.995, 0.005, -6.0)
        if not equivariant:
            fns[f"{tag}: whole update compiled"] = lambda a=nets["whole"]: compiled(a, buffer.sample(), 0.995, 0.005, -6.0)
        fns[f"{tag}: networks compiled"] = lambda a=nets["nets"]: sac_update(a, buffer.sample(), 0.995, 0.005, -6.0)
    for name, fn in fns.items():
        t = time.perf_counter()
        for _ in range(3):
            fn()
        compile_s[name] = time.perf_counter() - t
    times = interleaved_times(fns, args.rounds, args.updates)
    print("SAC update, 2x256, batch 256, 1 thread, median of interleaved rounds:")
    for name, t in times.items():
        eager = statistics.median(times[name.split(":")[0] + ": eager"])
        print(f"  {name:<42} {1e3 * statistics.median(t):6.2f} ms  {statistics.median(t) / eager:5.2f}x eager  "
              f"(first 3 calls {compile_s[name]:.0f} s)")


if __name__ == "__main__":
    main()
