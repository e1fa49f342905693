"""Gait-analysis functions on synthetic signals with known answers."""
import numpy as np
import pytest

from symslip.analysis.gait import (across_seeds, autocorrelation, cost_of_transport, gait_metrics, periodicity,
                                   phase_binned, stride_period)

QUAD = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")


def square(t, period, offset):
    return ((np.mod(t / period + offset, 1.0)) < 0.5).astype(float)


def test_cost_of_transport_known_value():
    # 10 W for 2 s moving 4 m with 2 kg: CoT = 20 / (2 * 9.81 * 4).
    assert cost_of_transport(np.full(200, 10.0), 0.01, 2.0, 4.0) == pytest.approx(20 / (2 * 9.81 * 4))
    assert cost_of_transport(np.ones(3), 0.01, 1.0, 0.0) == float("inf")


def test_periodic_vs_aperiodic():
    dt, T = 0.005, 0.3
    t = np.arange(0, 6, dt)
    periodic = np.sin(2 * np.pi * t / T) + 0.3 * np.sin(4 * np.pi * t / T)
    noise = np.random.default_rng(0).normal(size=t.size)
    p = periodicity({"z": periodic, "noise": noise}, dt, T)
    assert p["z"] > 0.99 and abs(p["noise"]) < 0.1
    # a chirp is not periodic at the nominal period
    chirp = np.sin(2 * np.pi * (t / T) * (1 + 0.2 * t))
    assert autocorrelation(chirp, int(T / dt)) < 0.5
    with pytest.raises(ValueError):
        autocorrelation(periodic, 0)


@pytest.mark.parametrize("gait, offsets", [
    ("trot", {"FL_FOOT": 0, "HR_FOOT": 0, "FR_FOOT": 0.5, "HL_FOOT": 0.5}),
    ("pace", {"FL_FOOT": 0, "HL_FOOT": 0, "FR_FOOT": 0.5, "HR_FOOT": 0.5}),
    ("bound", {"FL_FOOT": 0, "FR_FOOT": 0, "HL_FOOT": 0.5, "HR_FOOT": 0.5}),
    ("pronk", {"FL_FOOT": 0, "FR_FOOT": 0, "HL_FOOT": 0, "HR_FOOT": 0}),
])
def test_quadruped_gait_classification(gait, offsets):
    t = np.arange(0, 3, 0.005)
    c = np.stack([square(t, 0.3, offsets[f]) for f in QUAD], axis=1)
    assert gait_metrics(c, 0.005, QUAD)["gait"] == gait


def test_biped_alternation_and_irregular():
    t = np.arange(0, 3, 0.005)
    alt = np.stack([square(t, 0.4, 0), square(t, 0.4, 0.5)], axis=1)  # duty 0.5 each, no flight: a walk
    assert gait_metrics(alt, 0.005, ("L", "R"))["gait"] == "walk"
    hop = np.stack([square(t, 0.4, 0)] * 2, axis=1)
    assert gait_metrics(hop, 0.005, ("L", "R"))["gait"] == "hop"
    rnd = (np.random.default_rng(1).random((t.size, 4)) > 0.5).astype(float)
    assert gait_metrics(rnd, 0.005, QUAD)["gait"] == "irregular"


def test_phase_binned_recovers_profile():
    phase = np.mod(np.linspace(0, 40 * np.pi, 4000), 2 * np.pi)
    vals = np.stack([np.cos(phase), np.ones_like(phase)], axis=1)
    b = phase_binned(vals, phase, bins=16)
    assert np.allclose(b["mean"][:, 0], np.cos(b["phase"]), atol=0.05)
    assert np.allclose(b["mean"][:, 1], 1.0) and np.all(b["std"][:, 1] < 1e-12)


def test_across_seeds_variance():
    out = across_seeds([{"cot": 1.0, "p": 0.9}, {"cot": 3.0, "p": 0.9}])
    assert out["cot"]["mean"] == 2.0 and out["cot"]["var"] == 1.0 and out["p"]["var"] == 0.0


def test_stride_period_counts_touchdowns_and_ignores_chatter():
    dt, period = 0.005, 0.25  # 50-step stride, half of it in stance
    t = np.arange(1000) * dt
    c = np.stack([square(t, period, 0.0), square(t, period, 0.5)], axis=1)
    assert stride_period(c, dt) == pytest.approx(period)
    chatter = c.copy()
    chatter[1::50, 0] = 0.0  # foot 0 bounces once right after each touch-down ...
    chatter[[s for k in range(75, 1000, 50) for s in (k + 2, k + 3)], 1] = 0.0  # ... foot 1 lifts 2 steps, lands again
    assert stride_period(chatter, dt) == pytest.approx(period, rel=0.02)
    assert stride_period(np.ones((100, 2)), dt) is None  # never lifts off: no stride
