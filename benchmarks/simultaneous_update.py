"""The default preset's update: ``sac_update`` (the actor after the critic step) against
``simultaneous_sac_update`` (every loss at the update's starting parameters), the latter one step after
the other and with its actor step on a second thread (each thread's kernels on one core, as the trainer
runs it on two cores), against ``sac_update`` at 1 and 2 intra-op threads, side by side in interleaved
rounds. Prints ms per update and ratios to ``sac_update`` at one thread, timed in two phases (the
2-thread ``sac_update`` before any second thread has run, which slows OpenMP's two-thread regions).

    python benchmarks/simultaneous_update.py [--rounds 20] [--updates 20]

Only the ratios measured in one run compare; the load average is printed (two cores: with anything
else running, the two-thread forms cannot overlap).
"""
from __future__ import annotations

import argparse
import copy
import os

import torch

from symslip.sac import SACAgent, make_networks, sac_update
from symslip.sac.update import TwoThreads, simultaneous_sac_update
from timing import default_preset_setup, print_interleaved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--updates", type=int, default=20)
    args = parser.parse_args()
    cfg, sym, replay = default_preset_setup()
    torch.manual_seed(0)
    nets = make_networks(sym, True, cfg.hidden, cfg.critic_norm)
    ent = -float(sym.action_layout.size)
    batches = [replay.sample() for _ in range(8)]
    agents = {}

    def form(name: str, update, intra: int, with_thread: bool):
        agent = SACAgent(*copy.deepcopy(nets), lr=cfg.lr, init_alpha=cfg.init_alpha)
        threads = TwoThreads(agent) if with_thread else None
        agents[name] = (agent, threads)
        i = [0]

        def run():
            torch.set_num_threads(intra)
            batch = batches[i[0] % len(batches)]
            i[0] += 1
            if update is sac_update:
                sac_update(agent, batch, cfg.gamma, cfg.tau, ent)
            else:
                simultaneous_sac_update(agent, batch, cfg.gamma, cfg.tau, ent, threads=threads)
        return run

    one = form("a", sac_update, 1, False)
    # two phases: once a second thread has run kernels, OpenMP's two-thread regions on this one slow
    # down (measured: 2-thread sac_update 1.9x the 1-thread one beside it, 0.82x without it)
    phases = [{"sac_update, 1 thread": one, "sac_update, 2 threads": form("b", sac_update, 2, False)},
              {"sac_update, 1 thread": one,
               "simultaneous, serial, 1 thread": form("c", simultaneous_sac_update, 1, False),
               "simultaneous, actor step on a 2nd thread": form("d", simultaneous_sac_update, 1, True)}]
    print(f"load average {os.getloadavg()[0]:.2f} (1 min); cores {len(os.sched_getaffinity(0))}")
    for fns in phases:
        print_interleaved(fns, args.rounds, args.updates, "sac_update, 1 thread")
    for _, threads in agents.values():
        if threads is not None:
            threads.close()


if __name__ == "__main__":
    main()
