"""Property tests of the SLIP gait, reference and space-time bounds (symslip.slip)."""

from __future__ import annotations

import importlib
import json
import math

import numpy as np
import pytest

from symslip.slip import (
    DIMS,
    ConstBound,
    NoGaitError,
    SlipBound,
    SlipParams,
    gait_summary,
    make_bound,
    periodic_gait,
    reference,
    reference_cache_info,
)

# the package attribute `reference` is the function, which shadows the submodule's name
reference_module = importlib.import_module("symslip.slip.reference")

BOLT = SlipParams(mass=1.25387789, r0=0.35, n_stance_legs=1)
SOLO = SlipParams(mass=2.17784899, r0=0.24, n_stance_legs=2)
ROBOT_SPEEDS = [(BOLT, 1.05), (BOLT, 2.10), (SOLO, 0.60), (SOLO, 0.96)]
ALL_SPEEDS = ROBOT_SPEEDS + [(BOLT, -1.05), (SOLO, -0.96)]
ids = [f"{'bolt' if p is BOLT else 'solo'}{v:+.2f}" for p, v in ALL_SPEEDS]


def foot_x(gait, t):
    """World x of the stance foot at times t (meaningful in stance)."""
    return gait.cycle(t) * gait.stride_length + gait.foot_x


def test_params():
    assert BOLT.k == pytest.approx(10.7 * 1.25387789 * 9.81 / 0.35)
    assert SOLO.k == pytest.approx(2 * 10.7 * 2.17784899 * 9.81 / 0.24)
    with pytest.raises(ValueError, match="mass"):
        SlipParams(mass=-1.0, r0=0.3, n_stance_legs=1)
    with pytest.raises(ValueError, match="n_stance_legs"):
        SlipParams(mass=1.0, r0=0.3, n_stance_legs=0)


@pytest.mark.parametrize("params,speed", [(BOLT, 2.10), (SOLO, 0.60), (BOLT, -1.05)])
def test_sampled_trajectory_obeys_slip_equations(params, speed):
    gait = periodic_gait(params, speed)
    dt = 1e-4
    ref = reference(params, speed, dt, horizon_s=1.5 * gait.period)
    s, st, cyc = ref.state, ref.in_stance, ref.cycle
    k = np.arange(2, ref.n_steps - 2)
    same = (st[k - 2] == st[k + 2]) & (cyc[k - 2] == cyc[k + 2]) & (st[k - 1] == st[k + 1])
    k = k[same]
    assert k.size > 0.9 * ref.n_steps
    # positions differentiate to the velocities
    pos, vel = s[:, [0, 2]], s[:, [3, 5]]
    np.testing.assert_allclose((pos[k + 1] - pos[k - 1]) / (2 * dt), vel[k], atol=1e-5)
    # velocities differentiate to the SLIP accelerations
    acc = (vel[k + 1] - vel[k - 1]) / (2 * dt)
    dx = s[k, 0] - foot_x(gait, ref.t[k])
    r = np.hypot(dx, s[k, 2])
    spring = params.k / params.mass * (params.r0 - r) / r
    model = np.where(
        st[k, None],
        np.stack([spring * dx, spring * s[k, 2] - params.g], axis=1),
        np.array([0.0, -params.g]),
    )
    np.testing.assert_allclose(acc, model, atol=1e-3)
    # stance: the leg is compressed and the foot stays on the ground at the touch-down spot
    assert np.all(r[st[k]] <= params.r0 + 1e-9)
    assert np.all(np.abs(s[:, 1]) == 0) and np.all(s[:, 4] == 0)
    # ground reaction force = spring force along the leg, zero in flight
    grf = ref.grf[k]
    np.testing.assert_allclose(grf[~st[k]], 0.0)
    np.testing.assert_allclose(grf[st[k]] / params.mass, np.stack([spring * dx, spring * s[k, 2]], 1)[st[k]], atol=1e-8)


@pytest.mark.parametrize("params,speed", ALL_SPEEDS, ids=ids)
def test_periodic_orbit_energy_and_speed(params, speed):
    gait = periodic_gait(params, speed)
    assert gait.periodicity_residual < 1e-6
    # apex to apex, one period apart: same height and forward velocity, x advanced by a stride
    a0, a1 = gait.state(np.array([gait.apex_time, gait.apex_time + gait.period]))
    assert abs(a0[5]) < 1e-12
    np.testing.assert_allclose(a1 - a0, [gait.stride_length, 0, 0, 0, 0, 0], atol=1e-6)
    assert abs(a0[2] - gait.apex_height) < 1e-6

    # mechanical energy over one cycle
    t = np.linspace(0.0, gait.period, 20001)
    s = gait.state(t)
    stance = gait.in_stance(t)
    r = np.hypot(s[:, 0] - foot_x(gait, t), s[:, 2])
    spring = np.where(stance, 0.5 * params.k * (params.r0 - r) ** 2, 0.0)
    energy = 0.5 * params.mass * (s[:, 3] ** 2 + s[:, 5] ** 2) + params.mass * params.g * s[:, 2] + spring
    assert np.ptp(energy) / energy.mean() < 1e-6

    # cycle-mean forward speed, from the velocity (∫ẋ dt / T) and from the stride
    assert np.trapz(s[:, 3], t) / gait.period == pytest.approx(speed, abs=1e-3)
    assert gait.mean_speed == pytest.approx(speed, abs=1e-3)
    assert np.sign(s[:, 3]).min() == np.sign(speed)  # never runs backwards
    assert 0.0 < gait.duty_factor < 1.0 and gait.flight_time > 0.0

    summary = gait_summary(gait)
    assert set(summary) == {
        "k", "touchdown_angle", "stance_time", "flight_time", "period", "apex_height",
        "duty_factor", "delta_xdot", "delta_zdot", "mean_speed", "periodicity_residual",
    }
    json.dumps(summary)
    # Δ = max − min over the cycle
    assert summary["delta_xdot"] == pytest.approx(np.ptp(s[:, 3]), rel=1e-4)
    assert summary["delta_zdot"] == pytest.approx(np.ptp(s[:, 5]), rel=1e-4)


def test_phase():
    ref = reference(BOLT, 2.10, 0.005, horizon_s=10.0)
    phi, cyc = ref.phase, ref.cycle
    assert np.all((0.0 <= phi) & (phi < 2 * math.pi))
    new_cycle = np.diff(cyc) != 0
    assert np.all(np.diff(cyc) >= 0) and cyc[-1] >= 20
    assert np.all(np.diff(phi)[~new_cycle] > 0.0)  # monotone within a cycle
    assert np.all(np.diff(phi)[new_cycle] < 0.0)  # wraps exactly at cycle ends
    np.testing.assert_array_equal(ref.in_stance, phi >= math.pi)
    assert ref.phase_at(0) == 0.0 and not ref.in_stance_at(0)
    # phase is linear in time within each phase: flight rate π/T_f, stance rate π/T_s
    g = ref.gait
    rates = np.diff(phi)[~new_cycle] / ref.dt
    inside_flight = (~ref.in_stance[:-1] & ~ref.in_stance[1:])[~new_cycle]
    np.testing.assert_allclose(rates[inside_flight], math.pi / g.flight_time)
    with pytest.raises(IndexError, match="horizon_s"):
        ref.state_at(ref.n_steps)
    with pytest.raises(IndexError):
        ref.phase_at(-1)


@pytest.mark.parametrize("kind", ["slip", "const"])
@pytest.mark.parametrize("params,speed", [(BOLT, 2.10), (SOLO, -0.96)])
def test_bound_contains_reference_and_rejects_just_beyond(kind, params, speed):
    ref = reference(params, speed, 0.005, horizon_s=5.0)
    bound = make_bound(kind, ref)
    assert bound.epsilon == {"slip": 0.75, "const": 2.0}[kind]
    steps = np.arange(ref.n_steps)
    assert bound.contains(ref.state, steps).all()
    assert all(bound.check(ref.state_at(k), k).inside for k in steps)

    r0, g = params.r0, ref.gait
    eps = bound.epsilon
    expected = {
        "slip": [math.inf, r0 / 2, r0 / 4, g.delta_xdot, g.delta_zdot / 2, g.delta_zdot / 2],
        "const": [math.inf, r0 / 2, math.inf, g.delta_xdot, math.inf, math.inf],
    }[kind]
    bounded = [i for i, v in enumerate(expected) if np.isfinite(v)]
    assert [DIMS[i] for i in bounded] == {"slip": ["y", "z", "xdot", "ydot", "zdot"], "const": ["y", "xdot"]}[kind]
    stance_step = int(np.argmax(ref.in_stance))
    for k in (0, stance_step, ref.n_steps - 1):
        rho, centre = bound.rho(k), bound.centre(k)
        np.testing.assert_allclose(rho, eps * np.array(expected))
        for i in bounded:
            for sign in (1.0, -1.0):
                s = ref.state_at(k).copy()
                s[i] = centre[i] + sign * 1.001 * rho[i]
                res = bound.check(s, k)
                assert not res.inside and res.violated == (DIMS[i],)
                s[i] = centre[i] + sign * 0.999 * rho[i]
                assert bound.check(s, k).inside
        far = ref.state_at(k) + np.where(np.isfinite(rho), 0.0, 1e3)  # unbounded dimensions
        assert bound.check(far, k).inside
    s = ref.state_at(0) + 10.0 * bound.rho(0).clip(max=1.0)
    assert set(bound.check(s, 0).violated) == {DIMS[i] for i in bounded}
    assert not bound.check(np.full(6, np.nan), 0).inside


def test_nearest_step_is_the_reference_state_itself_and_follows_a_shifted_phase():
    """The SLIP bound's nearest step to s_S(k) within half a cycle is k; to the state a few steps on it
    is that step; the window is clipped to the reference; an unbounded dimension does not count."""
    ref = reference(BOLT, 1.05, 0.005, horizon_s=3.0)
    bound, half = make_bound("slip", ref), int(np.ceil(ref.gait.period / ref.dt)) // 2
    for k in (0, 40, 97, ref.n_steps - 1):
        assert bound.nearest(ref.state_at(k), k - half, k + half) == k
        shifted = min(k + half // 2, ref.n_steps - 1)
        far = ref.state_at(shifted) + np.array([1e3, 0, 0, 0, 0, 0])  # x is unbounded
        assert bound.nearest(far, k - half, k + half) == shifted
    const = make_bound("const", ref)  # y and ẋ only, centred on the target speed at every step: a tie, the earliest
    assert const.nearest(ref.state_at(50), 40, 60) == 40


def test_const_bound_centres_on_target_speed():
    ref = reference(BOLT, 1.05, 0.005, horizon_s=2.0)
    bound = ConstBound(ref)
    s = ref.state_at(3).copy()
    s[3] = 1.05 + 0.99 * 2.0 * ref.gait.delta_xdot
    assert bound.check(s, 3).inside
    s[2] = 5.0  # height is free without SLIP
    assert bound.check(s, 3).inside
    assert not SlipBound(ref).check(s, 3).inside


@pytest.mark.parametrize("kind", ["slip", "const"])
def test_bound_rescaled_equals_bound_built_anew(kind):
    """The ε curriculum rescales each env's bound every step (`with_epsilon`): the half-widths
    must be those of a bound built at that ε, bit for bit, and the original must not move."""
    ref = reference(BOLT, 1.05, 0.005, horizon_s=3.0)
    bound = make_bound(kind, ref)
    before = bound.rho(7).copy()
    for eps in (1.5, 1.2345678901234, 0.75, 2.0, 1e-3, None):
        rescaled, fresh = bound.with_epsilon(eps), make_bound(kind, ref, eps)
        assert rescaled.epsilon == fresh.epsilon and type(rescaled) is type(fresh)
        for k in (0, 3, ref.n_steps - 1):
            np.testing.assert_array_equal(rescaled.rho(k), fresh.rho(k))
            np.testing.assert_array_equal(rescaled.centre(k), fresh.centre(k))
        steps = np.arange(ref.n_steps)
        wobble = ref.state + 0.9 * fresh.epsilon * 0.05 * np.sin(steps)[:, None]
        np.testing.assert_array_equal(rescaled.contains(wobble, steps), fresh.contains(wobble, steps))
    r0 = BOLT.r0
    np.testing.assert_array_equal(bound.with_epsilon(1.3).rho(0)[1], 1.3 * r0 / 2)  # the formula as written
    np.testing.assert_array_equal(bound.rho(7), before)
    assert bound.epsilon == {"slip": 0.75, "const": 2.0}[kind]
    with pytest.raises(ValueError, match="epsilon"):
        bound.with_epsilon(0.0)


def test_bound_errors():
    ref = reference(BOLT, 1.05, 0.005, horizon_s=2.0)
    with pytest.raises(ValueError, match="'slip', 'const'"):
        make_bound("box", ref)
    with pytest.raises(ValueError, match="epsilon"):
        SlipBound(ref, epsilon=-1.0)
    with pytest.raises(IndexError):
        SlipBound(ref).check(ref.state_at(0), ref.n_steps)


@pytest.mark.parametrize("speed", [0.0, 50.0, -50.0])
def test_no_gait_raises_helpful_error(speed):
    with pytest.raises(NoGaitError, match=r"no periodic SLIP running gait.*gaits were found for 0 < \|speed\| ≤ [0-9.]+ m/s"):
        periodic_gait(BOLT, speed)
    with pytest.raises(ValueError):  # NoGaitError is a ValueError
        reference(BOLT, speed, 0.005)


def test_nan_speed_raises():
    with pytest.raises(NoGaitError, match="finite"):
        periodic_gait(BOLT, float("nan"))


@pytest.mark.parametrize("params,speed", ROBOT_SPEEDS, ids=ids[:4])
def test_negative_speed_is_mirror(params, speed):
    fwd, bwd = periodic_gait(params, speed), periodic_gait(params, -speed)
    assert bwd.period == fwd.period and bwd.duty_factor == fwd.duty_factor
    assert bwd.touchdown_angle == -fwd.touchdown_angle
    assert bwd.delta_xdot == fwd.delta_xdot and bwd.delta_zdot == fwd.delta_zdot
    t = np.linspace(0.0, 3 * fwd.period, 1001)
    mirror = np.array([-1.0, 1.0, 1.0, -1.0, 1.0, 1.0])
    np.testing.assert_array_equal(bwd.state(t), fwd.state(t) * mirror)
    np.testing.assert_array_equal(bwd.grf(t), fwd.grf(t) * np.array([-1.0, 1.0]))
    np.testing.assert_array_equal(bwd.phase(t), fwd.phase(t))


def test_reference_is_cached(monkeypatch):
    first = reference(SOLO, 0.96, 0.005, horizon_s=3.0)
    info = reference_cache_info()

    def must_not_run(*args, **kwargs):
        raise AssertionError("the reference was recomputed")

    monkeypatch.setattr(reference_module, "periodic_gait", must_not_run)
    assert reference(SOLO, 0.96, 0.005, horizon_s=3.0) is first
    assert reference(SOLO, 0.96, dt=0.005, horizon_s=3, apex_height=1.05) is first
    assert reference_cache_info().hits == info.hits + 2
    assert not first.state.flags.writeable


def test_plot(tmp_path):
    from symslip.analysis.slip_plot import plot_reference

    ref = reference(BOLT, 2.10, 0.005, horizon_s=2.0)
    out = plot_reference(ref, SlipBound(ref), tmp_path / "ref.png", cycles=2)
    assert out.stat().st_size > 10_000
