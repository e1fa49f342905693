"""What the update's cost scales with: one SAC update of the ``default`` preset (Bolt, equivariant
actor, invariant LayerNorm critics, 3-step batches) at hidden widths 256 / 128 / 64, batch 256 and
128, on 1 and 2 torch threads, timed in interleaved rounds in one run (ratios to 2x256, batch 256,
1 thread). Were the update compute-bound, halving the width would cut its cost ~3-4x; the ratios
say how much of it is per-call overhead instead.

    python benchmarks/update_sizes.py [--rounds 15] [--updates 5]
"""
from __future__ import annotations

import argparse
import os
import statistics

import torch

from symslip.sac import SACAgent, make_networks, sac_update
from timing import default_preset_setup, interleaved_times


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--updates", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    fns = {}
    for batch in (256, 128):
        cfg, sym, buffer = default_preset_setup(batch)
        n, m = sym.obs_layout.size, sym.action_layout.size
        for width in (256, 128, 64):
            for threads in ((1, 2) if batch == 256 else (1,)):
                agent = SACAgent(*make_networks(sym, True, (width, width), cfg.critic_norm))

                def update(a=agent, b=buffer, t=threads) -> None:
                    torch.set_num_threads(t)
                    sac_update(a, b.sample(), cfg.gamma, cfg.tau, -float(m))
                    torch.set_num_threads(1)
                fns[f"2x{width}, batch {batch}, {threads} thread{'s' if threads > 1 else ''}"] = update
    for fn in fns.values():
        for _ in range(3):
            fn()
    times = interleaved_times(fns, args.rounds, args.updates)
    base = statistics.median(next(iter(times.values())))
    print(f"SAC update, preset 'default' ({cfg.robot}, obs {n}, action {m}); {args.rounds} interleaved rounds of "
          f"{args.updates}; load average {os.getloadavg()[0]:.1f}")
    for name, t in times.items():
        print(f"  {name:<30} median {1e3 * statistics.median(t):6.2f} ms  fastest {1e3 * min(t):6.2f} ms  "
              f"{statistics.median(t) / base:5.2f}x")


if __name__ == "__main__":
    main()
