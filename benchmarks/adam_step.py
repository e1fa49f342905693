"""The default preset's update (Bolt, batch 128, the simultaneous update) with its three Adam steps
taken by ``symslip.sac.adam.adam_step`` (the fused kernel called directly) against the same update
with ``opt.step()`` / ``opt.zero_grad()`` (torch.optim's Python around the same kernel), one step
after the other on one thread and with the actor step on a second thread, side by side in interleaved
rounds; plus one Adam step of the actor's and of the critics' parameters alone. The numbers are the
same either way (``tests/test_sac.py``); only the time differs.

    python benchmarks/adam_step.py [--rounds 15] [--updates 20]

Only the ratios measured in one run compare; the load average is printed.
"""
from __future__ import annotations

import argparse
import copy
import os
from contextlib import contextmanager

import torch

import symslip.sac.update as update
from symslip.sac import SACAgent, make_networks
from symslip.sac.adam import adam_step
from symslip.sac.update import TwoThreads, simultaneous_sac_update
from timing import default_preset_setup, print_interleaved


@contextmanager
def optimizer_steps(fast: bool):
    """`symslip.sac.update`'s Adam steps by `adam_step` (fast) or by torch.optim's own methods."""
    saved = update.adam_step, update.zero_grad
    if not fast:
        update.adam_step, update.zero_grad = (lambda opt: opt.step()), (lambda opt: opt.zero_grad(set_to_none=True))
    try:
        yield
    finally:
        update.adam_step, update.zero_grad = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--updates", type=int, default=20)
    args = parser.parse_args()
    cfg, sym, replay = default_preset_setup(batch_size=128)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    nets = make_networks(sym, True, cfg.hidden, cfg.critic_norm)
    ent = -float(sym.action_layout.size)
    batches = [replay.sample() for _ in range(8)]

    def form(fast: bool, second_thread: bool):
        agent = SACAgent(*copy.deepcopy(nets), lr=cfg.lr, init_alpha=cfg.init_alpha)
        threads = TwoThreads(agent) if second_thread else None
        i = [0]

        def run():
            with optimizer_steps(fast):
                simultaneous_sac_update(agent, batches[i[0] % len(batches)], cfg.gamma, cfg.tau, ent, threads=threads)
            i[0] += 1
        return run, threads

    def alone(params, fast: bool):
        opt = torch.optim.Adam(params, lr=cfg.lr, fused=True)
        for p in params:
            p.grad = torch.randn_like(p)
        opt.step()  # the state exists from here on

        def run():
            if fast:
                adam_step(opt)
            else:
                opt.step()
        return run

    forms = {"update, 1 thread, opt.step()": form(False, False), "update, 1 thread, adam_step": form(True, False),
             "update, 2 threads, opt.step()": form(False, True), "update, 2 threads, adam_step": form(True, True)}
    actor_params = [p.detach().clone() for p in nets[0].parameters()]
    critic_params = [p.detach().clone() for p in SACAgent(*copy.deepcopy(nets)).critics.parameters()]
    steps = {}
    for which, params in (("actor", actor_params), ("critics", critic_params)):
        steps[f"one Adam step, {which}, opt.step()"] = alone(params, False)
        steps[f"one Adam step, {which}, adam_step"] = alone([p.clone() for p in params], True)
    print(f"Bolt default update (batch 128), {args.rounds} interleaved rounds of {args.updates} calls; "
          f"ms per call, ratio to the first of each table; load average {os.getloadavg()[0]:.1f}")
    print_interleaved({name: run for name, (run, _) in forms.items()}, args.rounds, args.updates,
                      base="update, 1 thread, opt.step()")
    print_interleaved(steps, args.rounds, args.updates, base="one Adam step, actor, opt.step()")
    for _, threads in forms.values():
        if threads is not None:
            threads.close()


if __name__ == "__main__":
    main()
