"""Shared by the benchmarks: wall time of several functions measured in interleaved rounds, so that
a busy moment of the machine falls on all of them alike."""
from __future__ import annotations

import time
from collections.abc import Callable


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
