"""Tests of the SLIP-bounded locomotion environment: API, reward, bound, determinism, MDP symmetry."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import symslip.envs  # noqa: F401  (registers the envs)
from symslip.analysis.evaluate import end_reason
from symslip.envs import make_env
from symslip.envs.terms.starts import WIDE_START_NOISE, slip_foot
from symslip.slip import NoGaitError

SPEEDS = {"bolt": 1.05, "solo": 0.60}


def rollout(env, actions, **reset_kw):
    obs, info = env.reset(**reset_kw)
    out = {"obs": [obs], "rew": [], "term": [], "com": [info["com_state"]]}
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out["obs"].append(obs)
        out["rew"].append(r)
        out["term"].append(term)
        out["com"].append(info["com_state"])
        if term or trunc:
            break
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("robot", ["bolt", "solo"])
@pytest.mark.parametrize("bound", ["slip", "const"])
def test_gymnasium_env_checker(robot, bound):
    env = make_env(robot, speed=SPEEDS[robot], bound=bound)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.close()


def test_registered_ids():
    env = gym.make("symslip/Solo-v0", speed=0.96, bound="const")
    assert env.unwrapped.robot.name == "solo" and env.unwrapped.config.speed == 0.96
    env.close()


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_observation_layout_matches_space_and_state(robot):
    env = make_env(robot, speed=SPEEDS[robot])
    lay = env.unwrapped.symmetry.obs_layout
    assert env.observation_space.shape == (lay.size,)
    obs, info = env.reset(seed=0)
    parts = lay.split(obs)
    q, v = env.unwrapped.sim.get_state()
    assert np.allclose(parts["q"], q[7:], atol=1e-6)
    assert np.isclose(parts["z_G"][0], info["com_state"][2], atol=1e-6)
    assert np.allclose(info["com_state"], info["reference_state"], atol=1e-6)  # starts on the reference
    assert np.allclose(parts["h_G"][:3] / env.unwrapped.robot.mass, info["com_state"][3:], atol=1e-5)  # R_B = I
    assert np.allclose(parts["phase"] ** 2 @ np.ones(2), 1.0, atol=1e-6)
    assert set(np.unique(parts["contacts"])) <= {0.0, 1.0}
    env.close()


def test_reward_range_and_zero_on_termination():
    env = make_env("bolt", speed=1.05)
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    rewards, terminated = [], False
    for _ in range(400):
        _, r, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6))
        rewards.append(r)
        if terminated or truncated:
            break
    assert terminated, "random torques should leave the SLIP bound"
    assert all(0.0 <= r <= 1.0 for r in rewards) and max(rewards) > 0
    assert rewards[-1] == 0.0 and info["violated"]
    env.close()


@pytest.mark.parametrize("kick, dim", [((0.0, 3.0, 0.0), "ydot"), ((0.0, 0.0, 3.0), "zdot"), ((3.0, 0.0, 0.0), "xdot")])
def test_push_out_of_bound_names_dimension(kick, dim):
    env = make_env("bolt", speed=1.05)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    lin, ang = sim.client.getBaseVelocity(sim.body)
    sim.client.resetBaseVelocity(sim.body, list(np.add(lin, kick)), ang)
    _, r, terminated, _, info = env.step(np.zeros(6))
    assert terminated and r == 0.0 and dim in info["violated"]
    assert info["reference_in_stance"] == env.unwrapped.reference.in_stance_at(1)
    phase = " in stance" if info["reference_in_stance"] else " in flight"
    assert end_reason(terminated, info) == "+".join(info["violated"]) + phase
    assert end_reason(False, info) == "time limit"
    env.close()


def test_const_bound_ignores_height():
    env = make_env("bolt", speed=1.05, bound="const")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    lin, ang = sim.client.getBaseVelocity(sim.body)
    sim.client.resetBaseVelocity(sim.body, [lin[0], lin[1], lin[2] + 3.0], ang)
    _, r, terminated, _, _ = env.step(np.zeros(6))
    assert not terminated and r > 0
    env.close()


def test_same_seed_same_rollout_and_independent_envs():
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (60, 6))
    a, b = make_env("bolt"), make_env("bolt")
    ra = rollout(a, actions, seed=5)
    # Interleave a second env in the same process: it must not disturb the first.
    b.reset(seed=9)
    a.reset(seed=5)
    for t, act in enumerate(actions[: len(ra["rew"])]):
        b.step(-act)
        obs, r, *_ = a.step(act)
        assert np.array_equal(obs, ra["obs"][t + 1]) and r == ra["rew"][t]
    rb = rollout(b, actions, seed=5)
    assert np.array_equal(rb["obs"], ra["obs"])
    assert not np.array_equal(rollout(a, actions, seed=6)["obs"][0], ra["obs"][0])
    a.close(), b.close()


LEVERS_ON = {"action": "pd", "observation": "joint_velocity", "start": "flight"}
LATERAL = {**LEVERS_ON, "observation": "lateral"}
GAIT = {**LEVERS_ON, "clock": "legs", "stance_reward": 0.5, "leg_reward": 0.5, "leg_clearance": 0.04, "swing_reward": 0.5}
WIDE = {**GAIT, "start": "wide"}
STANCE = {**GAIT, "start": "stance"}
STRIDE = {**GAIT, "start": "stride"}


@pytest.mark.parametrize("robot, levers", [("bolt", {}), ("solo", {}), ("bolt", LEVERS_ON), ("solo", LEVERS_ON),
                                           ("bolt", LATERAL), ("solo", LATERAL), ("bolt", GAIT), ("solo", GAIT),
                                           ("bolt", WIDE), ("solo", WIDE), ("bolt", STANCE), ("solo", STANCE),
                                           ("bolt", STRIDE), ("bolt", {**GAIT, "reference": "feasible"}),
                                           ("bolt", {**GAIT, "reference": "feasible", "leg_lateral": True,
                                                     "upright_reward": 0.5}),
                                           ("solo", {**GAIT, "leg_lateral": True, "upright_reward": 0.5})])
def test_mdp_is_symmetric(robot, levers):
    """A mirrored start and mirrored actions give the mirrored rollout, for every group element.

    Tolerance: with group-averaged inertials, sphere collisions and the direct (Dantzig) contact
    solver the simulator mirrors to round-off, so float32 observations agree to 1e-5 and rewards
    to 1e-9 over 45 steps. (Later in these wide-bound random rollouts the body falls onto the
    ground on several redundant contacts, whose forces the contact LCP does not fix uniquely, and
    mirrored Solo pairs may split; inside the SLIP bound the body never reaches the ground.)
    """
    speed, steps = SPEEDS[robot], 45
    # A wide bound (ε = 10) keeps random-action episodes alive long enough to compare the steps.
    base = make_env(robot, speed=speed, epsilon=10.0, **levers)
    sym = base.unwrapped.symmetry
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, base.action_space.shape[0]))
    ref = rollout(base, actions, seed=11)
    assert len(ref["rew"]) == steps, "the reference rollout should not terminate"
    for k, g in enumerate(sym.elements):
        mirrored = make_env(robot, speed=-speed if sym.flips_forward(g) else speed, epsilon=10.0, **levers)
        mir = rollout(mirrored, [sym.mirror_action(a, g) for a in actions], seed=11, options={"mirror": g})
        assert len(mir["obs"]) == len(ref["obs"])
        err = np.abs(mir["obs"] - sym.mirror_obs(ref["obs"], g)).max()
        assert err < 1e-5, f"{sym.element_names[k]}: observation mirror error {err}"
        assert np.allclose(mir["rew"], ref["rew"], rtol=0, atol=1e-9)
        assert np.array_equal(mir["term"], ref["term"])
        if k > 0:  # the mirrored rollout really is a different trajectory
            assert np.abs(mir["obs"] - ref["obs"]).max() > 1e-2
        mirrored.close()
    base.close()


def test_full_length_episode_truncates():
    env = make_env("bolt", max_episode_steps=30, epsilon=20.0)
    env.reset(seed=0)
    for t in range(30):
        *_, terminated, truncated, _ = env.step(np.zeros(6))
        assert not terminated and truncated == (t == 29)
    env.close()


def test_bad_inputs():
    with pytest.raises(NoGaitError):
        make_env("bolt", speed=40.0)
    env = make_env("bolt")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(6, np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="bound"):
        make_env("bolt", bound="tube")
    env.close()


def test_render_rgb_array():
    env = make_env("bolt", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 1
    env.close()


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_joint_velocity_field_and_pd_targets(robot):
    """q̇ is a typed field holding q̇/q̇_max; the PD posture is group-invariant, so a mirrored PD action
    is the mirrored joint target (the action representation maps targets as it maps torques)."""
    env = make_env(robot, speed=SPEEDS[robot], action="pd", observation="joint_velocity")
    u = env.unwrapped
    sym, card = u.symmetry, u.robot
    assert sym.obs_layout.fields[-1].name == "qdot"
    obs, _ = env.reset(seed=2)
    obs, *_ = env.step(np.full(env.action_space.shape, 0.3))
    q, v = u.sim.get_state()
    assert np.allclose(sym.obs_layout.split(obs)["qdot"], v[6:] / card.limits.velocity, atol=1e-6)
    lateral = make_env(robot, speed=SPEEDS[robot], action="pd", observation="lateral")
    assert [f.name for f in lateral.unwrapped.symmetry.obs_layout.fields[-2:]] == ["qdot", "y_error"]
    lateral.reset(seed=2)
    obs_l, *_, info = lateral.step(np.full(env.action_space.shape, 0.3))
    assert np.array_equal(obs_l[:-1], obs)  # the same state, one more field
    assert np.isclose(obs_l[-1], info["com_state"][1] - info["reference_state"][1], atol=1e-6)
    for g in sym.elements:  # y flips under the sagittal reflection, not under the transversal one
        R = u.group.base_matrix(u.group.index(g))
        assert lateral.unwrapped.symmetry.obs_layout.matrix(g)[-1, -1] == R[1, 1]
    lateral.close()
    a = np.random.default_rng(1).uniform(-1, 1, card.n_joints)
    for g in sym.elements:
        J = sym.action_matrix(g)
        assert np.allclose(J @ card.nominal_posture, card.nominal_posture)
        target = card.nominal_posture + card.pd.action_scale * a
        assert np.allclose(card.nominal_posture + card.pd.action_scale * (J @ a), J @ target)
    env.close()


def test_pd_torques_track_the_target_and_respect_limits():
    env = make_env("bolt", action="pd", epsilon=20.0)
    u = env.unwrapped
    env.reset(seed=0)
    *_, info = env.step(np.ones(6))
    assert np.all(np.abs(info["torque"]) <= u.robot.limits.torque + 1e-12)
    assert np.all(info["torque"] > 0)  # targets far above the posture: every joint pushes up, saturated
    for _ in range(40):  # holding a target, the PD loop settles near it (gravity and contacts aside)
        *_, info = env.step(np.full(6, 0.2))
    q, _ = u.sim.get_state()
    assert np.abs(q[7:] - (u.robot.nominal_posture + 0.2)).max() < 0.15
    env.close()


def test_flight_starts_lie_in_flight_with_the_feet_clear():
    env = make_env("bolt", start="flight")
    u = env.unwrapped
    assert len(u.start.steps) > 5 and np.all(u.reference.phase[u.start.steps] < np.pi)
    starts = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        starts.add(u._start_step)
        assert np.allclose(info["com_state"], info["reference_state"], atol=1e-6)
        assert u.sim.contacts().sum() == 0
    assert len(starts) > 3
    env.close()


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_stance_starts_put_the_carrying_set_on_the_ground_standing_still(robot):
    import pinocchio as pin

    env = make_env(robot, speed=SPEEDS[robot], start="stance")
    u = env.unwrapped
    leads = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        leads.add(u._lead)
        assert u.reference.in_stance[u._start_step] and u.reference.cycle[u._start_step] == 0
        assert np.allclose(info["com_state"], info["reference_state"], atol=1e-6)
        carrying = u.carrying(u._start_step)
        assert np.array_equal(u.sim.contacts(), carrying)  # exactly the carrying set touches the ground
        q, v = u.sim.get_state()
        data = u.model.createData()
        pin.forwardKinematics(u.model, data, q, v)
        pin.updateFramePlacements(u.model, data)
        for f, frame in enumerate(u.body.feet):
            if carrying[f]:
                vel = pin.getFrameVelocity(u.model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
                assert np.linalg.norm(vel) < 1e-6, f"stance foot {f} slides at {vel}"
                # the SLIP leg's forward offset from the hip
                hip = data.oMi[u.body.leg_tops[f]].translation
                assert abs(data.oMf[frame].translation[0] - hip[0] - slip_foot(u.reference, u._start_step)[0]) < 1e-3
    assert leads == {0, 1}
    env.close()


def test_stride_starts_take_the_cards_posture_for_the_leading_side():
    env = make_env("bolt", start="stride")
    u = env.unwrapped
    posture = u.robot.stride_posture
    assert posture is not None and not np.allclose(posture, u.robot.nominal_posture)
    seen, fractions = set(), []
    for seed in range(12):
        env.reset(seed=seed)
        q, _ = u.sim.get_state()
        carrying = u.carrying(u._start_step)
        # FL_FOOT carries with lead 0: the card's posture; FR_FOOT: its sagittal mirror (HAA negated, legs swapped)
        full = posture if carrying[0] else np.r_[-posture[3], posture[4:6], -posture[0], posture[1:3]]
        nominal = u.robot.nominal_posture
        lam = np.dot(q[7:] - nominal, full - nominal) / np.dot(full - nominal, full - nominal)
        assert 0.0 <= lam <= 1.0 + 1e-3  # a fraction of the way from nominal to the stride posture
        assert np.abs(q[7:] - (nominal + lam * (full - nominal))).max() <= 2 * u.config.reset_noise
        fractions.append(lam)
        assert u.sim.contacts().sum() == 0 and u.reference.phase[u._start_step] < np.pi
        seen.add(int(carrying[0]))
    assert seen == {0, 1} and max(fractions) > 0.7 and min(fractions) < 0.3
    env.close()
    with pytest.raises(ValueError, match="stride_posture"):
        make_env("solo", speed=SPEEDS["solo"], start="stride")


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_wide_starts_spread_the_posture_and_keep_the_feet_clear(robot):
    env = make_env(robot, speed=SPEEDS[robot], start="wide")
    u = env.unwrapped
    offsets = []
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        q, _ = u.sim.get_state()
        assert np.allclose(info["com_state"], info["reference_state"], atol=1e-6)
        assert u.sim.foot_clearance(q) > 0.0 and u.sim.contacts().sum() == 0
        assert u.reference.phase[u._start_step] < np.pi
        offsets.append(q[7:] - u.robot.nominal_posture)
    offsets = np.abs(offsets)
    assert offsets.max() <= WIDE_START_NOISE + 1e-12
    assert np.median(offsets) > 0.3 * WIDE_START_NOISE  # far wider than the default 0.02 rad
    env.close()


def test_unknown_lever_and_missing_pd_gains_are_named(tmp_path):
    import yaml

    from symslip.robots import load_robot

    with pytest.raises(ValueError, match="unknown action 'velocity'; valid: 'torque', 'pd'"):
        make_env("bolt", action="velocity")
    with pytest.raises(ValueError, match="observation"):
        make_env("bolt", observation="vision")
    card = yaml.safe_load(load_robot("solo12").card_path.read_text())
    card.pop("pd")
    card["urdf"] = str(load_robot("solo12").urdf_path)
    (tmp_path / "nopd.yaml").write_text(yaml.safe_dump(card))
    with pytest.raises(ValueError, match="no field 'pd'"):
        make_env(str(tmp_path / "nopd.yaml"), speed=0.6, action="pd")


def test_feasible_reference_is_the_searched_orbit_at_the_same_speed():
    from symslip.robots.capacity import leg_capacity
    from symslip.slip import feasible_reference_params

    env = make_env("solo", speed=0.96, reference="feasible")
    u = env.unwrapped
    robot = u.robot
    k_rel, apex = feasible_reference_params(robot.mass, robot.r0, robot.n_stance_legs, 0.96, leg_capacity(robot))
    assert (u.reference.params.k_rel, u.apex_height) == (k_rel, apex) and k_rel != 10.7
    ref = u.reference
    assert ref.params.k_rel == k_rel
    from symslip.slip import periodic_gait

    gait = periodic_gait(ref.params, 0.96, apex_height=apex)
    cycles = 4 * int(round(gait.period / u.dt))
    assert abs(np.mean(ref.state[:cycles, 3]) - 0.96) < 0.02  # still the task's speed over whole cycles
    obs, info = env.reset(seed=0)
    assert np.allclose(info["com_state"], info["reference_state"], atol=1e-6)
    env.close()


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_gait_clock_alternates_the_card_stance_sets(robot):
    """clock="legs": each foot's stride phase ψ_f; the set carrying the stance alternates each SLIP
    cycle, the two sets are the card's alternating_stances, and both leading sides are drawn."""
    env = make_env(robot, speed=SPEEDS[robot], action="pd", clock="legs", epsilon=10.0)
    u = env.unwrapped
    lay = u.symmetry.obs_layout
    assert [f.name for f in lay.fields[-2:]] == ["clock_cos", "clock_sin"]
    feet_rep = lay.fields[[f.name for f in lay.fields].index("contacts")].rep
    assert lay.fields[-1].rep is feet_rep and lay.fields[-2].rep is feet_rep  # derived, not written anew
    sets = [[u.robot.feet.index(f) for f in s] for s in u.robot.alternating_stances]
    leads = set()
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        leads.add(u._lead)
        cycles, carriers = [], []
        for _ in range(120):
            obs, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
            parts = lay.split(obs)
            psi = np.arctan2(parts["clock_sin"], parts["clock_cos"]) % (2 * np.pi)
            carrying = info["carrying"]
            assert np.allclose(parts["clock_cos"] ** 2 + parts["clock_sin"] ** 2, 1.0, atol=1e-6)
            # a carrying foot is in the second half of its stride: ψ = (φ + 2π) / 2 ≥ π
            assert np.all((psi >= np.pi - 1e-6) == (carrying > 0.5))
            assert sorted(np.flatnonzero(carrying).tolist()) in [sorted(s) for s in sets]
            cycles.append(u.reference.cycle[u._step])
            carriers.append(tuple(carrying))
            if terminated:
                break
        for (c0, a), (c1, b) in zip(zip(cycles, carriers), zip(cycles[1:], carriers[1:])):
            assert (a == b) == (c0 == c1)  # the carrying set changes exactly when the SLIP cycle does
    assert leads == {0, 1}
    env.close()


def weighted_steps(lever: str, seed: int, actions: np.ndarray, **levers):
    """The same start and actions in two Bolt envs, the reward lever ``lever`` at 0 and at 0.5: yields
    (r at 0, r at 0.5, the 0.5 env, its step info) per step, checking that the two roll out alike
    (same contacts, same ends), until the episode ends."""
    envs = [make_env("bolt", action="pd", epsilon=10.0, **levers, **{lever: w}) for w in (0.0, 0.5)]
    for env in envs:
        env.reset(seed=seed)
    try:
        for a in actions:
            (_, r0, t0, _, i0), (_, r1, t1, _, i1) = (env.step(a) for env in envs)
            assert t0 == t1 and np.array_equal(i0["contacts"], i1["contacts"])
            yield r0, r1, envs[1], i1
            if t0:
                break
    finally:
        for env in envs:
            env.close()


def test_stance_reward_scales_r_p_by_the_off_sets_ground_contact():
    """r(w) = r(0)·(1 − w·share of the off set's feet on the ground), same start, same actions."""
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (80, 6))
    penalised = 0
    for r0, r1, _, info in weighted_steps("stance_reward", 3, actions, clock="legs"):
        off = 1.0 - info["carrying"]
        share = float(off @ info["contacts"]) / off.sum()
        assert r1 == pytest.approx(r0 * (1 - 0.5 * share), abs=1e-12)
        penalised += share > 0
    assert penalised > 0  # the rollout did put an off foot down


def test_leg_reward_scales_r_p_by_the_carrying_feet_tracking_the_slip_leg():
    """r(w) = r(0)·(1 − w + w·kernel), same start and actions; the kernel is 1 where the carrying feet
    sit on the SLIP leg (a stance start puts them there) and falls as a foot leaves it."""
    actions = np.random.default_rng(2).uniform(-0.5, 0.5, (60, 6))
    kernels = []
    for r0, r1, env, _ in weighted_steps("leg_reward", 4, actions, clock="legs"):
        kernel = env.reward_terms["leg_reward"].tracking(env.sim.get_state()[0], env._step)
        assert 0.0 <= kernel <= 1.0
        assert r1 == pytest.approx(r0 * (1 - 0.5 + 0.5 * kernel), abs=1e-12)
        kernels.append(kernel)
    assert np.ptp(kernels) > 0.1  # the rollout moved the feet off and onto the SLIP leg
    stance = make_env("bolt", action="pd", clock="legs", leg_reward=0.5, start="stance")
    for seed in range(3):
        stance.reset(seed=seed)
        assert stance.reward_terms["leg_reward"].tracking(stance.sim.get_state()[0], stance._step) == pytest.approx(1.0, abs=1e-6)
    # The SLIP leg in stance reaches the cycle's foot point: its length is r0 − |F| / k.
    ref = stance.reference
    st = ref.in_stance
    dx, height = stance.reward_terms["leg_reward"].targets
    assert np.all(height[st] == 0.0)  # the foot on the ground ...
    legs = np.hypot(dx[st], ref.state[st, 2])  # ... and the CoM above it
    assert legs == pytest.approx(ref.params.r0 - np.linalg.norm(ref.grf[st], axis=1) / ref.params.k, abs=1e-9)
    # In flight, at rest length and the touch-down angle: the foot on the ground where the CoM is at
    # touch-down height, i.e. right at the other leg's lift-off and at touch-down.
    theta = ref.gait.touchdown_angle
    assert dx[~st] == pytest.approx(ref.params.r0 * np.sin(theta))
    assert height[~st] == pytest.approx(np.maximum(0.0, ref.state[~st, 2] - ref.params.r0 * np.cos(theta)), abs=1e-12)
    stance.close()


def test_leg_clearance_raises_the_flight_target_from_lift_off_to_touch_down_only():
    """leg_clearance=h lifts leg_reward's flight target by h·cos(φ/2): h at the other leg's lift-off,
    0 at touch-down, nothing in stance; the same state then scores lower with its foot on the ground."""
    h = 0.04
    base = make_env("bolt", action="pd", clock="legs", leg_reward=0.5)
    lifted = make_env("bolt", action="pd", clock="legs", leg_reward=0.5, leg_clearance=h)
    ref = base.reference
    flight = ~ref.in_stance
    (dx0, z0), (dx1, z1) = base.reward_terms["leg_reward"].targets, lifted.reward_terms["leg_reward"].targets
    assert np.array_equal(dx0, dx1) and np.array_equal(z0[~flight], z1[~flight])
    assert z1[flight] - z0[flight] == pytest.approx(h * np.cos(ref.phase[flight] / 2), abs=1e-12)
    lift_off = np.flatnonzero(flight[1:] & ~flight[:-1])[0] + 1  # a flight's first step: ~ the full clearance
    assert z1[lift_off] - z0[lift_off] > 0.95 * h
    touch_down = np.flatnonzero(flight[:-1] & ~flight[1:])[1]  # a flight's last step: ~ none
    assert z1[touch_down] - z0[touch_down] < 0.1 * h
    assert z1[lift_off + 1: lift_off + 3].min() > z0[lift_off + 1: lift_off + 3].max()
    # A posture on the ground scores less when the target is raised.
    base.reset(seed=0)
    q = base.sim.get_state()[0].copy()
    q[2] -= base.sim.foot_clearance(q)  # every foot on the ground
    assert lifted.reward_terms["leg_reward"].tracking(q, lift_off) < base.reward_terms["leg_reward"].tracking(q, lift_off)
    base.close(); lifted.close()


def test_swing_reward_scales_r_p_in_stance_by_the_off_set_on_its_swing_path():
    """swing_reward=w: r(w) = r(0)·(1 − w + w·kernel) at the reference's stance steps, r(0) in its
    flights; the path runs from the SLIP's lift-off point behind the hip to its touch-down point
    ahead, leg_clearance above the ground, and a foot on it scores 1, a tucked one less."""
    h = 0.03
    actions = np.random.default_rng(3).uniform(-0.5, 0.5, (80, 6))
    kernels = []
    for r0, r1, env, _ in weighted_steps("swing_reward", 5, actions, clock="legs", leg_reward=0.5, leg_clearance=h):
        if env.reference.in_stance[env._step]:
            kernel = env.reward_terms["swing_reward"].tracking(env.sim.get_state()[0], env._step)
            assert 0.0 <= kernel <= 1.0
            assert r1 == pytest.approx(r0 * (1 - 0.5 + 0.5 * kernel), abs=1e-12)
            kernels.append(kernel)
        else:
            assert r1 == r0
            with pytest.raises(ValueError, match="in flight"):
                env.reward_terms["swing_reward"].tracking(env.sim.get_state()[0], env._step)
    assert len(kernels) > 5 and np.ptp(kernels) > 0.05
    env = make_env("bolt", action="pd", clock="legs", leg_reward=0.5, leg_clearance=h, swing_reward=0.5)
    ref, (dx, height) = env.reference, env.reward_terms["swing_reward"].targets
    st = ref.in_stance
    assert np.isnan(dx[~st]).all() and np.isnan(height[~st]).all() and np.all(height[st] == h)
    reach = ref.params.r0 * np.sin(ref.gait.touchdown_angle)
    first = np.flatnonzero(st[1:] & ~st[:-1])[0] + 1  # the first stance, step by step
    stance = np.arange(first, first + np.flatnonzero(~st[first:])[0])
    assert dx[stance[0]] == pytest.approx(-reach, rel=0.05) and dx[stance[-1]] == pytest.approx(reach, rel=0.05)
    assert np.all(np.diff(dx[stance]) > 0)  # behind the hip to ahead of it
    # A posture with the off foot placed on the path by IK scores 1; tucking it scores less.
    env.reset(seed=0)
    step = stance[len(stance) // 2]
    off = np.flatnonzero(1.0 - env.carrying(step))
    offset = np.array([dx[step], 0.0, 0.0])
    on_path, err = env.body.stance_pose(env.sim.get_state()[0], ref.state[step], offset, (1.0 - env.carrying(step)).astype(bool))
    lifted = on_path.copy()
    lifted[2] += h  # the whole robot up by the clearance: the foot on the path's height
    assert err < 1e-4
    assert env.reward_terms["swing_reward"].tracking(lifted, step) == pytest.approx(1.0, abs=1e-3)
    tucked = lifted.copy()
    knee = env.body.leg_dofs[off[0]][-1] + 1  # q index of the off leg's last joint
    tucked[knee] -= 0.8
    assert env.reward_terms["swing_reward"].tracking(tucked, step) < 0.9
    env.close()


def test_flight_starts_clear_the_ground_where_the_nominal_posture_does_not():
    """On the feasible reference (apex 0.9875 r0) Bolt's nominal posture has its feet in the ground
    at every flight step; flight starts then use the legs shortened by IK to FLIGHT_START_CLEARANCE
    at the apex, a mirror-symmetric posture, and no start touches the ground. The paper's reference
    keeps the nominal posture."""
    from symslip.envs.terms.starts import FLIGHT_START_CLEARANCE

    env = make_env("bolt", action="pd", start="flight", reference="feasible")
    q = env.robot.neutral_q()
    flight = np.flatnonzero(env.reference.phase[:len(env.reference.phase) // 4] < np.pi)
    assert max(env.sim.foot_clearance(env.body.posed(q, env.reference.state[k])) for k in flight) < 0
    posture = env.start.posture
    for k in range(len(env.group.names)):
        perm, sign = env.group.joint_map(k, env.robot.n_joints)
        mirrored = np.empty_like(posture)
        mirrored[perm] = sign * posture
        assert mirrored == pytest.approx(posture, abs=1e-12)
    q[7:] = posture
    assert env.sim.foot_clearance(env.body.posed(q, env.reference.state[env.start.apex_step])) == pytest.approx(
        FLIGHT_START_CLEARANCE, abs=1e-4)
    assert len(env.start.steps) > 1
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        assert env.sim.foot_clearance(env.sim.get_state()[0]) > 0 and not env.sim.contacts().any()
    env.close()
    paper = make_env("bolt", action="pd", start="flight")
    assert paper.start.posture is None
    paper.close()


def test_flight_bound_ends_episodes_on_a_foot_down_in_the_reference_flight_only():
    """flight_bound: a foot on the ground in the reference's flight ends the episode (flight_contact)
    except within FLIGHT_BOUND_MARGIN_S of a stance; the same rollout without it goes on."""
    from symslip.envs.terms.terminations import FLIGHT_BOUND_MARGIN_S, airborne

    env = make_env("bolt", action="pd", epsilon=10.0, flight_bound=True)
    free, ref = airborne(env.reference, env.config.control_hz), env.reference
    margin = int(round(FLIGHT_BOUND_MARGIN_S / env.dt))
    stance = np.flatnonzero(ref.in_stance[:400])
    assert not free[ref.in_stance].any()
    for k in range(1, 400):  # free steps are flight steps more than `margin` steps from every stance step
        assert free[k] == (not ref.in_stance[k] and np.abs(stance - k).min() > margin)
    plain = make_env("bolt", action="pd", epsilon=10.0)
    ends = 0
    for seed in range(3):
        for e in (env, plain):
            e.reset(seed=seed)
        while True:
            (_, _, t, tr, info), (_, _, t0, _, i0) = env.step(np.zeros(6)), plain.step(np.zeros(6))
            on_ground = info["contacts"].any()
            assert ("flight_contact" in info["violated"]) == bool(free[env._step] and on_ground)
            if t or tr:
                break
            assert not t0
        ends += "flight_contact" in info["violated"]
        assert not t0  # the bound alone does not end the same rollout there
    assert ends == 3  # the nominal posture lands before the flight's last 25 ms
    # Mirror-invariant: a mirrored start and mirrored actions end at the same step, for the same reason.
    sym = env.symmetry
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (60, 6))
    ref = rollout(env, actions, seed=5)
    assert ref["term"][-1]
    for g in sym.elements:
        mir = rollout(make_env("bolt", action="pd", epsilon=10.0, flight_bound=True),
                      [sym.mirror_action(a, g) for a in actions], seed=5, options={"mirror": g})
        assert np.array_equal(mir["term"], ref["term"]) and np.allclose(mir["rew"], ref["rew"], atol=1e-9)
    env.close(), plain.close()


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_pitch_bound_ends_episodes_where_the_base_pitches_past_it_even_in_a_push_grace(robot):
    """pitch_bound θ: the episode ends (violated ``pitch``) at the first step where the base's |pitch|
    exceeds θ, the pitch pinocchio's Z-Y-X angle; a push's grace that excuses the contact rules does not
    excuse it; a mirrored start and mirrored actions end at the same step for the same reason."""
    import pinocchio as pin

    from symslip.envs.terms.terminations import pitch, roll

    quats = np.random.default_rng(0).normal(size=(200, 4))
    for x in quats / np.linalg.norm(quats, axis=1, keepdims=True):
        q = np.concatenate([np.zeros(3), x])
        rpy = pin.rpy.matrixToRpy(pin.Quaternion(x).toRotationMatrix())
        assert abs(pitch(q) - rpy[1]) < 1e-9 and abs(roll(q) - rpy[0]) < 1e-9
    speed, limit = SPEEDS[robot], 0.15
    grace = {"randomise_push": 0.01, "randomise_push_interval_s": 5.0, "randomise_push_grace_s": 4.0,
             "randomise_push_grace_rules": True}
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (400, make_env(robot).action_space.shape[0]))
    ended = {}
    for fields in ({}, grace):
        env, plain = (make_env(robot, speed=speed, epsilon=10.0, **f, **fields) for f in ({"pitch_bound": limit}, {}))
        for e in (env, plain):
            e.reset(seed=2)
            if fields:
                e.unwrapped.randomisers["randomise_push"].pushes = {0: np.zeros(3)}  # 4 s of grace from step 0
        for t, a in enumerate(actions):
            (_, _, term, trunc, info), (_, _, term0, _, _) = env.step(a), plain.step(a)
            tilted = abs(pitch(env.unwrapped.sim.get_state()[0])) > limit
            assert ("pitch" in info["violated"]) == tilted and term == (tilted or term0)
            if term or trunc:
                break
        assert "pitch" in info["violated"] and not term0, "the rollout should end on the pitch bound alone"
        ended[bool(fields)] = t
        env.close(), plain.close()
    assert ended[True] == ended[False]  # the grace excused nothing of it
    env = make_env(robot, speed=speed, epsilon=10.0, pitch_bound=limit)
    ref, sym = rollout(env, actions, seed=2), env.symmetry
    for g in sym.elements:
        mirrored = make_env(robot, speed=-speed if sym.flips_forward(g) else speed, epsilon=10.0, pitch_bound=limit)
        mir = rollout(mirrored, [sym.mirror_action(a, g) for a in actions], seed=2, options={"mirror": g})
        assert np.array_equal(mir["term"], ref["term"]) and np.allclose(mir["rew"], ref["rew"], atol=1e-9)
        mirrored.close()
    env.close()
    for bad in (-0.1, 2.0, float("nan")):
        with pytest.raises(ValueError, match="pitch_bound") as err:
            make_env(robot, pitch_bound=bad)
        assert "\n" not in str(err.value)


def test_flight_reward_scales_r_p_by_the_feet_down_in_the_reference_flight():
    """flight_reward (the flight bound's soft form): r(w) = r(0)·(1 − w·share of feet down) where the
    flight bound would end the episode, r(0) elsewhere; same start, same actions."""
    actions = np.random.default_rng(4).uniform(-0.5, 0.5, (80, 6))
    penalised = 0
    from symslip.envs.terms.terminations import airborne

    for r0, r1, env, info in weighted_steps("flight_reward", 2, actions):
        share = info["contacts"].mean() if airborne(env.reference, env.config.control_hz)[env._step] else 0.0
        assert r1 == pytest.approx(r0 * (1 - 0.5 * share), abs=1e-12)
        penalised += share > 0
    assert penalised > 0


def test_upright_reward_scales_r_p_by_the_trunks_tilt():
    """upright_reward: r(w) = r(0)·(1 − w·min(1, (roll² + pitch²)/0.8²)), roll and pitch pinocchio's
    Z-Y-X angles of the base, same start and actions; the random rollout tilts, and is penalised."""
    import pinocchio as pin

    actions = np.random.default_rng(7).uniform(-1.0, 1.0, (150, 6))
    tilts = []
    for r0, r1, env, _ in weighted_steps("upright_reward", 5, actions):
        x = env.unwrapped.sim.get_state()[0][3:7]
        roll, pitch, _ = pin.rpy.matrixToRpy(pin.Quaternion(x).toRotationMatrix())
        tilt = min(1.0, (roll**2 + pitch**2) / 0.8**2)
        assert r1 == pytest.approx(r0 * (1 - 0.5 * tilt), rel=1e-7)  # the angles agree to ~1e-9
        tilts.append(tilt)
    assert max(tilts) > 0.05 and len(tilts) > 20
    with pytest.raises(ValueError, match="upright_reward must be in"):
        make_env("bolt", upright_reward=1.5)


def test_sync_reward_scales_r_p_by_the_share_of_split_stance_sets():
    """sync_reward: r(w) = r(0)·(1 − w·share of the stance sets with some but not all feet down), same
    start and actions (Solo: its diagonal pairs); a biped's one-foot sets are never split."""
    envs = [make_env("solo", action="pd", epsilon=10.0, clock="legs", sync_reward=w) for w in (0.0, 0.5)]
    actions = np.random.default_rng(6).uniform(-0.5, 0.5, (120, envs[0].action_space.shape[0]))
    sets = [np.flatnonzero(envs[1].stance_sets.member == k) for k in (0, 1)]
    assert sorted(map(len, sets)) == [2, 2]
    split_steps = 0
    for env in envs:
        env.reset(seed=2)
    for a in actions:
        (_, r0, t0, _, i0), (_, r1, t1, _, i1) = (env.step(a) for env in envs)
        assert t0 == t1 and np.array_equal(i0["contacts"], i1["contacts"])
        c = i1["contacts"]
        share = sum(0 < c[f].sum() < len(f) for f in sets) / 2
        assert r1 == pytest.approx(r0 * (1 - 0.5 * share), abs=1e-12)
        split_steps += share > 0
        if t0:
            break
    assert split_steps > 0
    for r0, r1, _, _ in weighted_steps("sync_reward", 2, np.zeros((60, 6)), clock="legs"):
        assert r1 == r0
    with pytest.raises(ValueError, match="sync_reward must be in"):
        make_env("solo", clock="legs", sync_reward=1.5)
    for env in envs:
        env.close()


def test_leg_scale_is_the_kernel_width():
    """leg_scale=s: k = exp(−‖e‖²/(s·r0)²), so for Bolt's one carrying foot ln k scales as 1/s²;
    a wider kernel still scores a foot far from its target (a tucked leg)."""
    narrow = make_env("bolt", action="pd", clock="legs", leg_reward=0.5)
    wide = make_env("bolt", action="pd", clock="legs", leg_reward=0.5, leg_scale=0.5)
    narrow.reset(seed=0), wide.reset(seed=0)  # the same leading side: the same carrying foot
    q = narrow.sim.get_state()[0].copy()
    kn, kw = narrow.reward_terms["leg_reward"].tracking(q, 3), wide.reward_terms["leg_reward"].tracking(q, 3)
    assert 0 < kn < kw < 1
    assert np.log(kw) == pytest.approx(np.log(kn) * (0.25 / 0.5) ** 2, rel=1e-9)
    with pytest.raises(ValueError, match="leg_scale must be a positive fraction of r0"):
        make_env("bolt", leg_reward=0.5, leg_scale=0.0)
    narrow.close(); wide.close()


def test_leg_lateral_adds_the_carrying_feet_offset_from_the_com_to_the_kernel():
    """leg_lateral: k = mean_f exp(−(e_x² + e_z² + e_y²)/σ²), e_y = the carrying set's mean foot y − the
    CoM's y, so each foot's sagittal score is multiplied by exp(−e_y²/σ²): for Bolt's one foot, the
    foot under the CoM scores as before, one under its hip less; Solo's diagonal pair straddles it."""
    import pinocchio as pin

    for robot in ("bolt", "solo"):
        plain = make_env(robot, action="pd", clock="legs", leg_reward=0.5)
        lateral = make_env(robot, action="pd", clock="legs", leg_reward=0.5, leg_lateral=True)
        plain.reset(seed=1), lateral.reset(seed=1)
        q = plain.sim.get_state()[0].copy()
        for step in (3, 30):  # in flight and in the stance
            feet = np.flatnonzero(lateral.carrying(step))
            k0, k1 = plain.reward_terms["leg_reward"].tracking(q, step), lateral.reward_terms["leg_reward"].tracking(q, step)
            data = lateral.body.data  # its kinematics at q, from the call above
            e_y = np.mean([data.oMf[lateral.body.feet[f]].translation[1] for f in feet]) - pin.centerOfMass(lateral.model, data, q)[1]
            sigma = lateral.config.rewards.leg.scale * lateral.reference.params.r0
            assert k1 == pytest.approx(k0 * np.exp(-e_y**2 / sigma**2), rel=1e-9)
            if robot == "bolt":  # the nominal posture's foot is under its hip, ~6 cm beside the CoM
                assert abs(e_y) > 0.04 and k1 < 0.9 * k0
        plain.close(), lateral.close()
    with pytest.raises(ValueError, match="leg_lateral .* needs leg_reward > 0"):
        make_env("bolt", leg_lateral=True)


def test_apex_height_sets_the_reference_orbit():
    """apex_height=a: the reference's CoM peaks at a·r0 (the paper leaves the apex free; 1.05 by
    default), a lower apex shortens the flight, and the bound follows the new orbit's Δż."""
    low, base = make_env("bolt", apex_height=0.98), make_env("bolt")
    r0 = low.unwrapped.robot.r0
    assert low.reference.state[:, 2].max() == pytest.approx(0.98 * r0, abs=1e-4)
    assert base.reference.state[:, 2].max() == pytest.approx(1.05 * r0, abs=1e-4)
    assert low.reference.gait.flight_time < base.reference.gait.flight_time
    assert low.apex_height == 0.98 and base.apex_height == 1.05
    assert low.bound.rho(10)[5] < base.bound.rho(10)[5]  # Δż_S shrinks with the flight
    with pytest.raises(ValueError, match="apex_height is chosen by reference 'feasible'"):
        make_env("bolt", reference="feasible", apex_height=1.0)
    with pytest.raises(ValueError, match="apex_height must be a positive number"):
        make_env("bolt", apex_height=-1.0)
    low.close(); base.close()


def test_gait_lever_errors_are_named(tmp_path):
    with pytest.raises(ValueError, match="unknown clock 'stride'; valid: 'none', 'legs'"):
        make_env("bolt", clock="stride")
    with pytest.raises(ValueError, match="stance_reward"):
        make_env("bolt", stance_reward=2.0)
    with pytest.raises(ValueError, match="leg_reward must be in"):
        make_env("bolt", leg_reward=-0.1)
    with pytest.raises(ValueError, match="flight_reward must be in"):
        make_env("bolt", flight_reward=1.5)
    with pytest.raises(ValueError, match=r"leg_clearance must be in \[0, r0"):
        make_env("bolt", leg_reward=0.5, leg_clearance=-0.01)
    with pytest.raises(ValueError, match="leg_clearance .* needs leg_reward > 0"):
        make_env("bolt", leg_clearance=0.03)
    with pytest.raises(ValueError, match="swing_reward must be in"):
        make_env("bolt", swing_reward=1.5)
    with pytest.raises(ValueError, match="swing_reward's path .* needs leg_clearance > 0"):
        make_env("bolt", leg_reward=0.5, swing_reward=0.5)
    import yaml

    from symslip.robots import RobotError, load_robot

    card = yaml.safe_load(load_robot("bolt").card_path.read_text())
    card["urdf"] = str(load_robot("bolt").urdf_path)
    del card["alternating_stances"]
    path = tmp_path / "bolt_plain.yaml"
    path.write_text(yaml.safe_dump(card))
    with pytest.raises(ValueError, match="alternating_stances"):
        make_env(str(path), clock="legs")
    card["alternating_stances"] = [["FL_FOOT", "FR_FOOT"], []]
    path = tmp_path / "bolt_bad.yaml"  # a new path: cards are cached by path
    path.write_text(yaml.safe_dump(card))
    with pytest.raises(RobotError, match="alternating_stances"):
        load_robot(path)
    card["alternating_stances"] = [["FL_FOOT"], ["FR_FOOT"]]
    card["stride_posture"] = {"FL_KNEE": -1.0}
    path = tmp_path / "bolt_bad_stride.yaml"
    path.write_text(yaml.safe_dump(card))
    with pytest.raises(RobotError, match="stride_posture"):
        load_robot(path)
    with pytest.raises(ValueError, match="unknown start 'run'; valid: 'apex', 'flight', 'wide', 'stance', 'stride'"):
        make_env("bolt", start="run")


def test_stance_bound_ends_the_episode_when_the_off_set_lands_in_stance():
    """stance_bound: both feet down in the reference's stance (a hop) ends the episode, named."""
    env = make_env("bolt", action="pd", epsilon=10.0, stance_bound=True)
    free = make_env("bolt", action="pd", epsilon=10.0, clock="legs")  # same draws, no stance bound
    u = env.unwrapped
    for e in (env, free):
        e.reset(seed=0)
    for t in range(400):
        _, _, terminated, _, info = env.step(np.zeros(6))
        *_, free_terminated, _, _ = free.step(np.zeros(6))
        if terminated:
            break
        off = 1.0 - info["carrying"]
        assert not (u.reference.in_stance[u._step] and off @ info["contacts"] > 0)
    assert terminated and not free_terminated and "stance_legs" in info["violated"]
    assert u.reference.in_stance[u._step] and (1.0 - info["carrying"]) @ info["contacts"] > 0
    env.close(), free.close()
