"""Where a training run's threads and processes run: CPU affinity (Linux ``sched_setaffinity``).

``affinity="split"`` (`SACConfig.affinity`) divides the cores the process may use in two halves:
the learner's main thread (collection, the critic step and its target) keeps the first, and the
simultaneous update's actor-step thread shares the second with the env workers, which step the
envs while the updates run, at idle priority (``SCHED_IDLE``): they run in the time the actor
step leaves (it waits while the main thread collects and between updates) and never delay it,
where the kernel's scheduler, left to place three busy threads on two cores, takes time from the
main thread, the run's critical path. It is meant for one run that has the machine to itself: on
cores kept busy by other work, idle-priority workers get almost no time. Where a run's numbers are
computed does not change them, only how fast.
"""
from __future__ import annotations

import os
from collections.abc import Iterable

AFFINITIES = ("none", "split")
"""SACConfig.affinity: "none" (the scheduler places every thread) | "split" (see the module docstring)."""


def allowed() -> set[int]:
    """The cores this thread may run on."""
    return set(os.sched_getaffinity(0))


def halves(cores: Iterable[int]) -> tuple[set[int], set[int]]:
    """(first, second) half of ``cores`` in ascending order, the first the larger for an odd count:
    {0, 1} → ({0}, {1}); {0, 1, 2} → ({0, 1}, {2}). ValueError for fewer than two cores."""
    ordered = sorted(cores)
    if len(ordered) < 2:
        raise ValueError(f"splitting cores needs at least two, got {ordered}")
    cut = (len(ordered) + 1) // 2
    return set(ordered[:cut]), set(ordered[cut:])


def pin(cores: set[int], pid: int = 0) -> None:
    """Run thread (or process) ``pid`` on ``cores`` only; 0: the calling thread."""
    os.sched_setaffinity(pid, cores)


def idle_priority(pid: int) -> None:
    """Let process ``pid`` run only on otherwise idle cores (``SCHED_IDLE``)."""
    os.sched_setscheduler(pid, os.SCHED_IDLE, os.sched_param(0))
