"""Time the SLIP reference: cold build of a 10 s reference and the per-control-step sampling
cost (state + phase + bound check) that the env pays, for Bolt at 2.10 m/s, 200 Hz.

Run: python benchmarks/slip_reference.py
"""

from __future__ import annotations

import time

import numpy as np

from symslip.slip import SlipBound, SlipParams, clear_reference_cache, reference

BOLT = SlipParams(mass=1.25387789, r0=0.35, n_stance_legs=1)
SPEED, DT, HORIZON = 2.10, 0.005, 10.0


def main() -> None:
    builds = []
    for _ in range(3):
        clear_reference_cache()
        t0 = time.perf_counter()
        ref = reference(BOLT, SPEED, DT, HORIZON)
        builds.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    assert reference(BOLT, SPEED, DT, HORIZON) is ref
    cached = time.perf_counter() - t0
    bound = SlipBound(ref)

    rng = np.random.default_rng(0)
    states = ref.state + 0.01 * rng.standard_normal(ref.state.shape)
    n_steps, repeats = ref.n_steps, 10
    t0 = time.perf_counter()
    for _ in range(repeats):
        for k in range(n_steps):
            ref.state_at(k)
            ref.phase_at(k)
            bound.check(states[k], k)
    per_step = (time.perf_counter() - t0) / (repeats * n_steps)

    print(f"Bolt {SPEED} m/s, dt = {DT} s, horizon {HORIZON} s ({n_steps} steps)")
    print(f"cold build (gait solve + sampling), best of 3: {min(builds) * 1e3:8.1f} ms")
    print(f"cached reference() call:                       {cached * 1e6:8.1f} us")
    print(f"per step state_at + phase_at + check:          {per_step * 1e6:8.2f} us "
          f"(= {1.0 / per_step:,.0f} steps/s; budget at 1000 steps/s: 1000 us)")


if __name__ == "__main__":
    main()
