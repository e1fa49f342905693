"""Leg force capacity (symslip.robots.capacity) and SLIP force feasibility (symslip.slip.feasibility)."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from symslip.cli import main
from symslip.robots import load_robot
from symslip.robots.capacity import leg_capacity
from symslip.slip import (
    NoGaitError,
    SlipParams,
    feasible_gait,
    feasible_reference_params,
    force_profile,
    periodic_gait,
)
from symslip.slip import feasibility
from symslip.slip.feasibility import MIN_FLIGHT


@pytest.fixture(scope="module")
def bolt():
    return load_robot("bolt")


@pytest.fixture(scope="module")
def solo():
    return load_robot("solo")


def params_of(robot, k_rel: float = 10.7) -> SlipParams:
    return SlipParams(mass=robot.mass, r0=robot.r0, n_stance_legs=robot.n_stance_legs, k_rel=k_rel)


def sagittal_links(robot, hip: str, knee: str, foot: str) -> tuple[float, float]:
    """Thigh and shank lengths in the x-z plane from the URDF placements."""
    m = robot.model
    thigh = m.jointPlacements[m.getJointId(knee)].translation
    shank = m.frames[m.getFrameId(foot)].placement.translation
    return float(np.hypot(thigh[0], thigh[2])), float(np.hypot(shank[0], shank[2]))


def knee_limited(thigh: float, shank: float, length: float, tau: float = 2.7) -> float:
    """Force along the hip→foot line held by the knee: τ / (knee's distance from that line)."""
    a = (thigh**2 - shank**2 + length**2) / (2 * length)  # along the line, from the hip
    return tau / math.sqrt(thigh**2 - a**2)


@pytest.mark.parametrize("name", ["bolt", "solo"])
def test_capacity_positive_and_grows_as_the_leg_straightens(name):
    cap = leg_capacity(load_robot(name))
    assert np.all(cap.axial > 0) and np.all(np.isfinite(cap.axial))
    # a bent knee is a longer lever for the leg force: capacity falls as the leg shortens
    assert np.all(np.diff(cap.axial) >= -1e-9 * cap.axial[:-1])
    assert cap.axial[-1] > 2 * cap.axial[0]
    np.testing.assert_allclose(cap.vertical, cap.axial, rtol=1e-12)  # foot under the hip
    with pytest.raises(ValueError, match="hip-to-foot lengths"):
        cap(cap.lengths[0] / 2)


def test_capacity_matches_hand_computation(bolt, solo):
    # Solo: hip flexion + knee; a force along the hip→foot line loads only the knee
    thigh, shank = sagittal_links(solo, "FL_HFE", "FL_KFE", "FL_FOOT")
    lengths = np.array([0.18, 0.24, 0.30])
    cap = leg_capacity(solo, lengths=lengths)
    np.testing.assert_allclose(cap.axial, [knee_limited(thigh, shank, L) for L in lengths], rtol=1e-9)
    # Bolt: also hip abduction, whose lever for the vertical force is the foot's lateral offset
    thigh, shank = sagittal_links(bolt, "FL_HFE", "FL_KFE", "FL_FOOT")
    data = bolt.model.createData()
    pin.framesForwardKinematics(bolt.model, data, bolt.neutral_q())
    offset = data.oMf[bolt.model.getFrameId("FL_FOOT")].translation[1] - data.oMi[bolt.model.getJointId("FL_HAA")].translation[1]
    lengths = np.array([0.26, 0.35, 0.395])
    cap = leg_capacity(bolt, lengths=lengths)
    expected = [min(knee_limited(thigh, shank, L), 2.7 / abs(offset)) for L in lengths]
    np.testing.assert_allclose(cap.axial, expected, rtol=1e-9)
    assert expected[-1] == pytest.approx(2.7 / abs(offset))  # near full reach the abduction limits


def test_capacity_along_a_tilted_leg(solo):
    straight, tilted = leg_capacity(solo), leg_capacity(solo, angle=0.3)
    # the knee alone holds the leg-axis force at any leg angle; a vertical force also loads the hip
    np.testing.assert_allclose(tilted.axial, straight.axial, rtol=1e-9)
    assert np.all(tilted.vertical < tilted.axial)
    with pytest.raises(ValueError, match="leg angle"):
        leg_capacity(solo, angle=2.0)


def test_demand_is_the_spring_force_per_stance_leg(solo):
    params = params_of(solo)
    gait = periodic_gait(params, 0.96)
    cap = leg_capacity(solo)
    prof = force_profile(gait, cap)
    t = gait.flight_time + prof.time[1:-1]
    s = gait.state(t)
    r = np.hypot(s[:, 0] - gait.foot_x, s[:, 2])
    np.testing.assert_allclose(prof.length[1:-1], r, rtol=1e-9)
    np.testing.assert_allclose(prof.axial[1:-1], params.k * (params.r0 - r) / 2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(prof.vertical[1:-1], gait.grf(t)[:, 1] / 2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(prof.ratio, prof.axial / cap(prof.length), rtol=1e-12)
    assert prof.worst_ratio == pytest.approx(prof.ratio.max())
    assert prof.axial[0] == pytest.approx(0.0, abs=1e-9) and prof.axial[-1] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="positive finite"):
        force_profile(gait, lambda r: np.zeros_like(r))


@pytest.mark.parametrize("speed", [0.6, 1.05, 2.1])
def test_mean_stance_force_carries_the_weight_through_the_period(bolt, speed):
    """Impulse balance of a periodic orbit: the stance legs' vertical impulse is m·g·T, so the mean
    vertical force per leg over the stance is m·g·T / (n·T_s) (the weight share a one-leg run asks of
    a single leg for the whole stance)."""
    params = params_of(bolt)
    gait = periodic_gait(params, speed)
    prof = force_profile(gait, leg_capacity(bolt))
    weight = params.mass * 9.81
    expected = weight * gait.period / (params.n_stance_legs * gait.stance_time)
    assert prof.mean_vertical == pytest.approx(expected, rel=2e-3)
    summary = prof.summary(weight)
    assert summary["mean_vertical_force_mg"] == pytest.approx(expected / weight, rel=2e-3)
    assert 0 < summary["mean_available_mg"] < np.inf


@pytest.fixture(scope="module")
def bolt_feasible(bolt):
    return feasible_gait(params_of(bolt), 1.05, leg_capacity(bolt))


def test_feasible_reference_params_are_kept_on_disk_bit_for_bit(bolt, solo, bolt_feasible, tmp_path, monkeypatch):
    monkeypatch.setenv(feasibility.CACHE_DIR_ENV, str(tmp_path))
    cap = leg_capacity(bolt)
    args = (bolt.mass, bolt.r0, bolt.n_stance_legs, 1.05, cap)
    found = (bolt_feasible.k_rel, bolt_feasible.apex_height)
    assert feasible_reference_params(*args) == found  # searched (the fixture's, cached in this process)
    files = list(tmp_path.glob("feasible-*.json"))
    assert len(files) == 1 and json.loads(files[0].read_text())["k_rel"] == found[0]

    def no_search(*a, **k):
        raise AssertionError("searched again")
    monkeypatch.setattr(feasibility, "feasible_gait", no_search)
    assert feasible_reference_params(*args) == found  # read back: the same two floats, no search
    with pytest.raises(AssertionError, match="searched again"):  # another input is another key
        feasible_reference_params(*args[:3], 1.06, cap)
    files[0].write_text("{not json")
    monkeypatch.setattr(feasibility, "feasible_gait", feasible_gait)
    assert feasible_reference_params(*args) == found  # unreadable: searched and rewritten
    assert json.loads(files[0].read_text())["apex_height"] == found[1]
    path = feasibility._cache_path(params_of(bolt), 1.05, cap, {})
    assert path == files[0]
    monkeypatch.setattr(feasibility, "_source_digest", lambda: "edited")
    assert feasibility._cache_path(params_of(bolt), 1.05, cap, {}) != path  # edited code: a new key
    assert feasibility._cache_path(params_of(bolt), 1.05, lambda r: r, {}) is None  # no digest(): not kept
    monkeypatch.setenv(feasibility.CACHE_DIR_ENV, "")
    assert feasibility._cache_path(params_of(bolt), 1.05, cap, {}) is None  # switched off
    assert len({c.digest() for c in (cap, leg_capacity(bolt, angle=0.2), leg_capacity(solo))}) == 3
    assert cap.digest() == leg_capacity(bolt, lengths=cap.lengths).digest()  # recomputed: the same content


def test_feasible_member_beats_the_paper_and_is_a_running_gait(bolt, bolt_feasible):
    cap = leg_capacity(bolt)
    paper = force_profile(periodic_gait(params_of(bolt), 1.05), cap)
    found = bolt_feasible
    assert found.worst_ratio < 0.8 * paper.worst_ratio
    gait = found.gait
    assert gait.params.mass == bolt.mass and gait.params.r0 == bolt.r0 and gait.params.n_stance_legs == 1
    assert gait.flight_time >= MIN_FLIGHT
    assert gait.periodicity_residual < 1e-8
    assert gait.mean_speed == pytest.approx(1.05, rel=1e-9)
    assert gait.touchdown_angle > 0 and gait.state(gait.flight_time + np.linspace(0, gait.stance_time, 200))[:, 3].min() > 0
    # energy of one cycle, independently of the module's own check
    p = gait.params
    t = np.linspace(0, gait.period, 1000, endpoint=False)
    s = gait.state(t)
    r = np.where(gait.in_stance(t), np.hypot(s[:, 0] - gait.foot_x, s[:, 2]), p.r0)
    e = 0.5 * p.mass * (s[:, 3] ** 2 + s[:, 5] ** 2) + p.mass * p.g * s[:, 2] + 0.5 * p.k * (p.r0 - r) ** 2
    assert np.ptp(e) < 1e-7 * e.mean()
    # the plain-number entry point gives the same member, which rebuilds the same demand
    k_rel, apex = feasible_reference_params(bolt.mass, bolt.r0, bolt.n_stance_legs, 1.05, cap)
    assert (k_rel, apex) == (found.k_rel, found.apex_height)
    again = force_profile(periodic_gait(params_of(bolt, k_rel), 1.05, apex_height=apex), cap)
    assert again.worst_ratio == pytest.approx(found.worst_ratio, rel=1e-9)
    # backwards: the mirror image (cached search)
    back = feasible_gait(params_of(bolt), -1.05, cap)
    assert back.gait.touchdown_angle == pytest.approx(-gait.touchdown_angle)
    assert back.worst_ratio == pytest.approx(found.worst_ratio, rel=1e-9)


def test_no_feasible_member_is_a_clear_error(bolt):
    cap = leg_capacity(bolt)
    with pytest.raises(NoGaitError, match="flight"):
        feasible_gait(params_of(bolt), 1.05, cap, apex_range=(0.5, 0.6))
    with pytest.raises(NoGaitError, match="nonzero speed"):
        feasible_gait(params_of(bolt), 0.0, cap)
    with pytest.raises(ValueError, match="k_rel_range"):
        feasible_gait(params_of(bolt), 1.05, cap, k_rel_range=(10.0, 5.0))


def test_cli_reports_the_worst_ratio(capsys, bolt, bolt_feasible):
    assert main(["slip", "bolt", "--speed", "1.05", "--json"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert paper["reference"] == "paper" and paper["k_rel"] == 10.7
    assert paper["worst_force_ratio"] > 1.0
    assert main(["slip", "bolt", "--speed", "1.05", "--json", "--feasible"]) == 0  # cached search
    feasible = json.loads(capsys.readouterr().out)
    assert feasible["worst_force_ratio"] == pytest.approx(bolt_feasible.worst_ratio)
    assert feasible["k_rel"] == bolt_feasible.k_rel and feasible["apex_height_rel"] == bolt_feasible.apex_height
