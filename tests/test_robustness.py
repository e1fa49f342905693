"""The perturbation suite: perturbations do what they say in PyBullet, runs are seeded, bad input is one line."""
import numpy as np
import pytest
from gymnasium import Wrapper

from symslip.analysis.perturbations import (GROUND_START_X, PERTURBATIONS, Perturbed, make_perturbation,
                                            parse_perturbation, robot_mass, simulation)
from symslip.analysis.robustness import Policy, measure, plot_survival, robustness_env, write_tables
from symslip.cli import main
from symslip.sac import episode_seed, preset_config

STEPS = 120


@pytest.fixture(scope="module")
def config():
    return preset_config("default", robot="bolt", max_episode_steps=STEPS)


def _policy(config, gain: float = 0.4) -> Policy:
    """A fixed deterministic feedback policy (no training): a seeded random linear map of the observation."""
    env = robustness_env(config)
    w = np.random.default_rng(7).normal(0.0, gain / np.sqrt(env.observation_space.shape[0]),
                                        (env.action_space.shape[0], env.observation_space.shape[0]))
    env.close()
    return Policy("linear", lambda obs: np.tanh(w @ obs), config)


class Applied(Wrapper):
    """Records the actions the env receives."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(np.array(action))
        return self.env.step(action)


def test_push_changes_the_com_velocity_by_the_asked_dv(config):
    for name, axis, dv in (("push_x", 3, -0.5), ("push_y", 4, 0.3)):
        nominal = robustness_env(config)
        pushed = Perturbed(robustness_env(config), make_perturbation(name, dv, push_step=10), seed=3)
        nominal.reset(seed=11)
        pushed.reset(seed=11)
        first = pushed.perturbation.first
        assert 10 <= first < 10 + round(nominal.unwrapped.reference.gait.period / nominal.unwrapped.dt)
        zero = np.zeros(nominal.action_space.shape, dtype=np.float32)
        for t in range(first + 1):
            a = nominal.step(zero)[4]["com_state"]
            b = pushed.step(zero)[4]["com_state"]
            if t < first:
                assert np.array_equal(a, b), t  # nothing changes before the push
        assert b[axis] - a[axis] == pytest.approx(dv, abs=0.03)  # one control step after it
        others = [k for k in (3, 4) if k != axis]
        assert abs(b[others[0]] - a[others[0]]) < 0.03
        nominal.close()
        pushed.close()


def test_payload_raises_the_base_mass_by_the_asked_share_and_keeps_its_inertia(config):
    env = robustness_env(config)
    sim = simulation(env)
    (base, _, inertia), total = sim.client.getDynamicsInfo(sim.body, -1)[:3], robot_mass(sim)
    Perturbed(env, make_perturbation("payload", 25.0))
    mass, _, after = sim.client.getDynamicsInfo(sim.body, -1)[:3]
    assert mass == pytest.approx(base + 0.25 * total) and robot_mass(sim) == pytest.approx(1.25 * total)
    assert after == pytest.approx(inertia, rel=1e-12)
    env.close()


@pytest.mark.parametrize("name, nominal", [("payload", 0.0), ("torque_limit", 0.0), ("friction", 1.0)])
def test_a_perturbation_at_its_nominal_magnitude_changes_nothing(config, name, nominal):
    policy = _policy(config)
    runs = []
    for env in (robustness_env(config), Perturbed(robustness_env(config), make_perturbation(name, nominal))):
        obs, _ = env.reset(seed=3)
        states = []
        for _ in range(60):
            obs, *_, info = env.step(policy.act(obs))
            states.append(info["com_state"])
        runs.append(np.asarray(states))
        env.close()
    assert np.array_equal(runs[0], runs[1])


def test_latency_applies_each_action_k_steps_late(config):
    inner = Applied(robustness_env(config))
    env = Perturbed(inner, make_perturbation("latency", 2))
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    given = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(6)]
    for a in given:
        env.step(a)
    assert len(inner.actions) == 6 and not np.any(inner.actions[:2])
    assert all(np.array_equal(a, b) for a, b in zip(inner.actions[2:], given[:4]))
    env.close()


def test_torque_limit_caps_the_applied_torque(config):
    peaks = []
    for pct in (0.0, 50.0):
        env = Perturbed(robustness_env(config), make_perturbation("torque_limit", pct))
        limit = simulation(env).robot.limits.torque
        env.reset(seed=2)
        rng = np.random.default_rng(1)
        peaks.append(max(np.max(np.abs(env.step(rng.uniform(-1, 1, env.action_space.shape))[4]["torque"] / limit))
                         for _ in range(40)))
        env.close()
    assert peaks[0] > 0.6 and peaks[1] <= 0.5 + 1e-9  # the nominal run uses more than the halved limit


def test_ground_step_is_where_the_map_says_and_its_contacts_are_reported(config):
    env = Perturbed(robustness_env(config), make_perturbation("step_height", -0.05))
    env.reset(seed=4)
    sim, p = simulation(env), env.perturbation
    for x, y in ((0.5, 0.0), (GROUND_START_X + 0.3, 0.2)):
        hit = sim.client.rayTest([x, y, 1.0], [x, y, -1.0])[0]
        assert hit[0] == sim.plane and hit[3][2] == pytest.approx(p.ground_height(x, y), abs=1e-6)
    assert p.ground_height(GROUND_START_X + 0.3, 0.2) == pytest.approx(-0.05)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    touched = any(env.step(zero)[4]["contacts"].any() for _ in range(60))
    assert touched  # the feet land on the new ground and the env sees it
    env.close()


def test_runs_are_seeded_and_repeatable(config, tmp_path):
    policy = _policy(config)
    points = [("push_y", 0.3), ("obs_noise", 0.05), ("rough_ground", 0.02)]
    kw = dict(push_step=20, correlation_length=0.1)
    a = measure(policy, points, 2, seed=5, **kw)
    b = measure(policy, points, 2, seed=5, **kw)
    c = measure(policy, points, 2, seed=6, **kw)
    assert a == b
    assert [r["per_episode"] for r in a] != [r["per_episode"] for r in c]
    assert [r["perturbation"] for r in a] == ["none", "push_y", "obs_noise", "rough_ground"]
    js, cs = write_tables(a, tmp_path, {"seed": 5})
    assert '"seed": 5' in js.read_text()
    assert len(cs.read_text().splitlines()) == 1 + len(a)
    assert plot_survival(a, tmp_path / "survival.png").stat().st_size > 0


def test_falls_are_told_apart_by_height_pitch_and_roll(config):
    """fall_cause names the criterion a base pose crosses; each episode's fell_by is its fall's, the
    row counts them, and the peak tilt after the onset is the largest |pitch| / |roll| it reached."""
    import pinocchio as pin

    from symslip.analysis.perturbations import FALL_HEIGHT, FALL_TILT, base_pose, fall_cause

    env = robustness_env(config)
    env.reset(seed=0)
    sim = simulation(env)
    q0, v0 = sim.get_state()
    for rpy, z, cause in [((0, 0, 0), None, None), ((0, FALL_TILT + 0.05, 0), None, "pitch"),
                          ((-(FALL_TILT + 0.05), 0.3, 0), None, "roll"), ((0, 0.2, 0), 0.9 * FALL_HEIGHT, "height")]:
        q = q0.copy()
        q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
        if z is not None:
            q[2] = z * sim.robot.r0
        sim.set_state(q, v0)
        assert fall_cause(sim) == cause and np.allclose(base_pose(sim)[1], rpy, atol=1e-6)
    env.close()
    row = measure(_policy(config, gain=3.0), [("push_x", -1.0)], 4, seed=3, push_step=10)[1]
    episodes = row["per_episode"]
    assert row["survived"] < 4  # the strong random gain and the push fell some
    for e in episodes:
        assert (e["fell_by"] is None) == e["survived"] and 0 <= e["peak_pitch"] and 0 <= e["peak_roll"]
        if e["fell_by"] in ("pitch", "roll"):
            assert max(e["peak_pitch"], e["peak_roll"]) > FALL_TILT
    assert sum(row[f"fell_by_{c}"] for c in ("height", "pitch", "roll")) == 4 - row["survived"]
    assert row["peak_pitch"] == np.median([e["peak_pitch"] for e in episodes])


def test_bound_criterion_matches_the_env_s_own_bound(config):
    """inside_bound is the SLIP bound the env ends episodes on, checked beside the fall criterion."""
    from symslip.sac import SACConfig, make_config_env

    policy = _policy(config)
    row = measure(policy, [], 3, seed=9)[0]
    bounded = make_config_env(SACConfig.from_dict({**config.to_dict(), "stance_bound": False}))
    for k, e in enumerate(row["per_episode"]):
        obs, _ = bounded.reset(seed=episode_seed(9, k))
        t, done = 0, False
        while not done:
            obs, _, terminated, truncated, info = bounded.step(policy.act(obs))
            t, done = t + 1, terminated or truncated
        expected = t - 1 if terminated else None
        if e["fell_at"] is not None and (expected is None or e["fell_at"] < expected):
            expected = None  # it fell before the bound would have ended it
        assert e["left_bound_at"] == expected, (k, e, t)
    assert any(e["left_bound_at"] is not None for e in row["per_episode"])
    bounded.close()


@pytest.mark.parametrize("spec, words", [
    ("shove=1", ["unknown perturbation 'shove'", *PERTURBATIONS]),
    ("friction=5", ["friction", "out of range", "[0.05, 2]"]),
    ("latency=1.5", ["latency", "integer", "[0, 3]"]),
    ("push_x", ["NAME=MAG"]),
])
def test_bad_input_is_one_line_listing_the_valid_ones(spec, words, tmp_path, capsys):
    assert main(["robustness", str(tmp_path), "--perturb", spec, "--out", str(tmp_path / "out")]) != 0
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err
    assert not (tmp_path / "out").exists()


def test_parse_perturbation_checks_every_magnitude():
    assert parse_perturbation("push_y=-0.3,0.3") == ("push_y", [-0.3, 0.3])
    with pytest.raises(ValueError, match="out of range"):
        parse_perturbation("push_y=0.3,3")


def test_mujoco_playback_agrees_with_pybullet_in_flight(config):
    pytest.importorskip("mujoco")
    from symslip.analysis.mujoco_playback import playback
    from symslip.envs.mujoco_sim import mujoco_env_factory

    trajectories, touched = [], []
    for env in (robustness_env(config), robustness_env(config, env_fn=mujoco_env_factory())):
        env.reset(seed=5)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        steps = [env.step(zero)[4] for _ in range(8)]
        touched.append(next((t for t, s in enumerate(steps) if s["contacts"].any()), len(steps)))
        trajectories.append(np.array([s["com_state"] for s in steps]))
        env.close()
    flight = min(touched)  # the same free flight under the same PD law until a foot touches down
    assert flight >= 3 and np.allclose(trajectories[0][:flight], trajectories[1][:flight], atol=1e-4)
    assert np.abs(trajectories[0][flight - 1] - trajectories[0][0]).max() > 1e-3  # and it moved
    a, b = (playback(_policy(config), 1, seed=4) for _ in range(2))
    assert a == b and a[0]["length"] >= 1
