"""CrossQ's update (``update="crossq"``: no target critics, batch-renormalised critics called once on
(s, a) and (s', a'), an actor step every ``policy_delay`` updates) against the default preset's
simultaneous SAC update, on the default preset's networks and shapes, side by side in interleaved
rounds: ms per update (CrossQ's averaged over whole policy-delay cycles) on 1 and 2 intra-op threads,
and the simultaneous update with its actor step on a second thread as the trainer runs it on two cores
(in a second phase, after the first: see below).

    python benchmarks/crossq_update.py [--rounds 15] [--updates 12] [--policy-delay 3]

Only the ratios measured in one run compare; the load average is printed (two cores: with anything
else running, the two-thread forms cannot overlap).
"""
from __future__ import annotations

import argparse
import copy
import os

import torch

from symslip.sac import SACAgent, make_networks
from symslip.sac.update import TwoThreads, crossq_update, simultaneous_sac_update
from timing import default_preset_setup, print_interleaved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--updates", type=int, default=12, help="updates per round (a multiple of the delay)")
    parser.add_argument("--policy-delay", type=int, default=3)
    args = parser.parse_args()
    cfg, sym, replay = default_preset_setup()
    ent = -float(sym.action_layout.size)
    batches = [replay.sample() for _ in range(8)]
    torch.manual_seed(0)
    sac_nets = make_networks(sym, True, cfg.hidden, cfg.critic_norm)
    crossq_nets = make_networks(sym, True, cfg.hidden, "batch_renorm")
    closers = []

    def simultaneous(intra: int, second_thread: bool):
        agent = SACAgent(*copy.deepcopy(sac_nets), lr=cfg.lr, init_alpha=cfg.init_alpha)
        threads = TwoThreads(agent) if second_thread else None
        if threads is not None:
            closers.append(threads)
        i = [0]

        def run():
            torch.set_num_threads(intra)
            i[0] += 1
            simultaneous_sac_update(agent, batches[i[0] % len(batches)], cfg.gamma, cfg.tau, ent, threads=threads)
        return run

    def crossq(intra: int, delay: int):
        agent = SACAgent(*copy.deepcopy(crossq_nets), lr=cfg.lr, init_alpha=cfg.init_alpha, targets=False,
                         adam_beta1=0.5)
        i = [0]

        def run():
            torch.set_num_threads(intra)
            i[0] += 1
            crossq_update(agent, batches[i[0] % len(batches)], cfg.gamma, cfg.tau, ent,
                          actor_step=i[0] % delay == 0)
        return run

    d = args.policy_delay
    one = simultaneous(1, False)
    # two phases, as benchmarks/simultaneous_update.py: once a second Python thread has run kernels,
    # OpenMP's two-thread regions on this one slow down, so the 2-thread CrossQ form comes first
    phases = [{"simultaneous, 1 thread": one, f"crossq, actor every {d}, 1 thread": crossq(1, d),
               "crossq, actor every update, 1 thread": crossq(1, 1),
               f"crossq, actor every {d}, 2 threads": crossq(2, d)},
              {"simultaneous, 1 thread": one, "simultaneous, actor step on a 2nd thread": simultaneous(1, True)}]
    print(f"default preset's networks ({list(cfg.hidden)}, equivariant), batch {cfg.batch_size}; "
          f"load average {os.getloadavg()[0]:.2f} (1 min); cores {len(os.sched_getaffinity(0))}")
    for fns in phases:
        print_interleaved(fns, args.rounds, args.updates, "simultaneous, 1 thread", warmup=2 * d)
    for threads in closers:
        threads.close()


if __name__ == "__main__":
    main()
