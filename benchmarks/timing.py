"""Shared by the benchmarks: wall time of several functions measured in interleaved rounds, so that
a busy moment of the machine falls on all of them alike."""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np


def interleaved_times(fns: dict[str, Callable[[], object]], rounds: int, calls: int) -> dict[str, list[float]]:
    """Per function, ``rounds`` mean wall times [s] of ``calls`` calls; round r times every function once."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t = time.perf_counter()
            for _ in range(calls):
                fn()
            times[name].append((time.perf_counter() - t) / calls)
    return times


def print_interleaved(fns: dict[str, Callable[[], object]], rounds: int, calls: int, base: str,
                      warmup: int = 5, width: int = 46) -> None:
    """Warm every function up, time them with `interleaved_times` and print, per function, the median
    and fastest round in ms and the median's ratio to function ``base``'s."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times = interleaved_times(fns, rounds, calls)
    ref = statistics.median(times[base])
    for name, t in times.items():
        med = statistics.median(t)
        print(f"{name:{width}s} {1e3 * med:6.2f} ms (fastest {1e3 * min(t):6.2f})  {med / ref:5.2f}x")


def default_preset_setup(batch_size: int | None = None, seed: int = 0):
    """(config, symmetry, replay) for timing one update of the ``default`` preset on its robot: the
    real env's symmetry, and a replay of 5 000 random n-step transitions of its shapes."""
    from symslip.sac import Replay, preset_config
    from symslip.sac.trainer import make_config_env

    cfg = preset_config("default")
    env = make_config_env(cfg)
    sym = env.unwrapped.symmetry
    env.close()
    n, m, k = sym.obs_layout.size, sym.action_layout.size, 5_000
    rng = np.random.default_rng(seed)
    replay = Replay(10_000, batch_size or cfg.batch_size, seed=seed)
    replay.add_batch(rng.normal(size=(k, n)), rng.uniform(-1, 1, (k, m)), rng.uniform(size=k),
                     rng.normal(size=(k, n)), rng.uniform(size=k) < 0.01, np.full(k, cfg.gamma ** cfg.n_step))
    return cfg, sym, replay
