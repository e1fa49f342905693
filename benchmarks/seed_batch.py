"""Seeds in one process: what the batched update costs per seed, and what a SeedBatch gains end to end.

1. One update of preset ``default`` (Bolt's dims, equivariant actor, invariant LayerNorm critics,
   batch 128, the simultaneous form on one thread) for N seeds stacked (`batched_sac_update`) against
   one seed's `simultaneous_sac_update`, timed in interleaved rounds: ms per seed-update and the
   ratio; the batched update's floating-point work (FlopCounterMode) and achieved GFLOP/s beside this
   machine's own float32 matmul rate at the same thread count, measured in the same run (a 256³ mm and
   a bmm of the batched update's largest GEMM shape).
2. End to end: N default Bolt seeds in one SeedBatch against one seed trained alone (same config,
   ``--env-steps`` per seed, no evaluations), their env steps per second after the warm-up, per seed
   and for the batch; the batch's speedup in env steps per second of all its seeds.

    python benchmarks/seed_batch.py [--seeds 1,2,5,10] [--rounds 20] [--env-steps 8000] [--threads 1]
                                    [--batch-seeds 5] [--device cuda]   (on a GPU: seed-updates per second)

Wall-clock figures compare only side by side in one run; the load average is printed.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from symslip.sac import SACAgent, make_networks
from symslip.sac.batched import BatchedAgent, batched_sac_update
from symslip.sac.seed_batch import SeedBatch, seed_configs
from symslip.sac.trainer import Trainer
from symslip.sac.update import simultaneous_sac_update
from timing import default_preset_setup, interleaved_times


def matmul_gflops(shape: tuple[int, ...], reps: int = 50) -> float:
    """GFLOP/s of a float32 mm (m, k, n) or bmm (b, m, k, n) on this thread count, hot in cache."""
    *b, m, k, n = shape
    x, y = torch.randn(*b, m, k), torch.randn(*b, k, n)
    op = torch.bmm if b else torch.mm
    for _ in range(5):
        op(x, y)
    t = time.perf_counter()
    for _ in range(reps):
        op(x, y)
    return 2 * (b[0] if b else 1) * m * k * n * reps / (time.perf_counter() - t) / 1e9


def update_costs(seeds: list[int], rounds: int, device: str = "cpu") -> None:
    cfg, sym, replay = default_preset_setup()
    m = sym.action_layout.size
    hp = (cfg.gamma, cfg.tau, -float(m))
    solo = SACAgent(*make_networks(sym, True, cfg.hidden, cfg.critic_norm), lr=cfg.lr, device=device)
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)

    def one() -> None:
        simultaneous_sac_update(solo, replay.sample().to(device), *hp)
        sync()
    fns = {"1 seed, simultaneous_sac_update": one}
    flops = {}
    for n in seeds:
        agent = BatchedAgent([SACAgent(*make_networks(sym, True, cfg.hidden, cfg.critic_norm), lr=cfg.lr,
                                       device=device) for _ in range(n)], cfg.lr)

        def batched(a=agent, n=n) -> None:
            batch = torch.stack([replay.sample() for _ in range(n)]).to(device)
            rows = batch.batch_size[1]
            noise = (torch.randn(n, rows, m, device=device), torch.randn(n, rows, m, device=device))
            batched_sac_update(a, batch, batch, noise, *hp)
            sync()
        name = f"{n} seeds, batched_sac_update"
        fns[name] = batched
        for _ in range(3):
            batched()
        with FlopCounterMode(display=False) as fc:
            batched()
        flops[name] = fc.get_total_flops()
    for fn in fns.values():
        for _ in range(3):
            fn()
    times = {k: statistics.median(v) for k, v in interleaved_times(fns, rounds, 5).items()}
    base = times["1 seed, simultaneous_sac_update"]
    width = max(map(len, fns))
    print(f"1. one update on {device}, preset 'default' ({cfg.robot}: obs {sym.obs_layout.size}, action {m}, hidden "
          f"{list(cfg.hidden)}, batch {cfg.batch_size}, {cfg.critic_norm} critics), {torch.get_num_threads()} "
          f"thread(s), median of {rounds} interleaved rounds:")
    for name, t in times.items():
        n = 1 if name.startswith("1 seed,") else int(name.split()[0])
        line = f"   {name:<{width}} {1e3 * t:7.2f} ms  {1e3 * t / n:6.2f} ms per seed  {base * n / t:5.2f}x one seed's rate"
        if name in flops:
            line += f"  {flops[name] / 1e9:6.3f} GFLOP  {flops[name] / t / 1e9:6.1f} GFLOP/s"
        print(line)
    top = max(seeds)
    if device != "cpu":
        print(f"   seed-updates per second: one seed {1 / base:.0f}; {top} seeds batched "
              f"{top / times[f'{top} seeds, batched_sac_update']:.0f}")
        return
    print(f"   this machine's float32 matmul: 256^3 mm {matmul_gflops((256, 256, 256)):.1f} GFLOP/s; "
          f"bmm {2 * top}x({cfg.batch_size}x256)@(256x256), the critics' hidden layer of {top} seeds: "
          f"{matmul_gflops((2 * top, cfg.batch_size, 256, 256)):.1f} GFLOP/s")


def end_to_end(n: int, env_steps: int, threads: int) -> None:
    from symslip.sac import preset_config

    cfg = preset_config("default", robot="bolt", total_steps=env_steps, eval_interval=0,
                        checkpoint_interval=10 * env_steps, threads=threads)
    start = max(cfg.warmup_steps, cfg.batch_size)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label in ("alone", "batch"):
            marks: dict[str, float] = {}

            def mark(step: int) -> None:
                if step >= start and "start" not in marks:
                    marks["start"] = time.perf_counter()
            configs = seed_configs(cfg, list(range(n)))
            if label == "alone":
                trainer = Trainer(configs[0], Path(tmp) / "alone")
                trainer.run(progress=False, callback=mark)
                seeds = 1
            else:
                batch = SeedBatch(configs, [Path(tmp) / f"batch{c.seed}" for c in configs])
                batch.run(progress=False, callback=mark)
                seeds = n
            elapsed = time.perf_counter() - marks["start"]
            results[label] = (seeds * (env_steps - start) / elapsed, elapsed)
    alone, batch = results["alone"][0], results["batch"][0]
    print(f"\n2. end to end, preset 'default' on Bolt, {env_steps} env steps per seed ({start} of warm-up not "
          f"timed), no evaluations, threads={threads}:")
    print(f"   1 seed alone:          {alone:7.1f} env steps/s")
    print(f"   {n} seeds in a batch:    {batch:7.1f} env steps/s in all, {batch / n:7.1f} per seed: "
          f"{batch / alone:4.2f}x the env steps per second of one seed alone; "
          f"{n} seeds one after another would take {n * alone / batch:4.2f}x the batch's wall-clock")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="1,2,5,10", help="batch sizes of the update timing")
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--env-steps", type=int, default=8000, help="env steps per seed end to end (0: skip)")
    p.add_argument("--batch-seeds", type=int, default=5, help="seeds of the end-to-end batch")
    p.add_argument("--threads", type=int, default=1, help="torch threads (the update timing and end to end)")
    p.add_argument("--device", default="cpu", help="the update timing's device (cpu or cuda)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; torch {torch.__version__}")
    update_costs([int(s) for s in args.seeds.split(",")], args.rounds, args.device)
    if args.env_steps:
        end_to_end(args.batch_seeds, args.env_steps, args.threads)


if __name__ == "__main__":
    main()
