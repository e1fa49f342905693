"""The MuJoCo simulation: the same model, conventions, PD law and symmetry as the PyBullet one."""
import numpy as np
import pinocchio as pin
import pytest

from symslip.cli import main
from symslip.envs import make_env
from symslip.envs.mujoco_sim import MujocoConfig, MujocoSimulation, mujoco_defaults
from symslip.envs.simulation import SimConfig, Simulation
from symslip.groups import analyse_robot
from symslip.robots import load_robot

DEFAULT_SOLO = {"speed": 0.96, "action": "pd", "observation": "joint_velocity", "start": "flight", "clock": "legs",
                "stance_bound": True}  # the default preset's Solo task


@pytest.fixture(scope="module")
def solo():
    robot = load_robot("solo")
    return robot, analyse_robot(robot)


def test_model_has_the_urdf_mass_and_joint_order(solo):
    robot, rs = solo
    sim = MujocoSimulation(rs)
    m = sim.mj_model
    assert m.body_mass.sum() == pytest.approx(robot.mass, rel=1e-9)
    assert m.body_mass.sum() == pytest.approx(pin.computeTotalMass(sim.model), rel=1e-12)
    assert m.nq == sim.model.nq and m.nv == sim.model.nv
    names = [m.joint(i).name for i in range(m.njnt) if m.jnt_qposadr[i] in sim._qadr]
    assert [m.joint(i).name for i in np.argsort(m.jnt_qposadr)][1:] == names
    order = [m.joint(int(np.flatnonzero(m.jnt_qposadr == a)[0])).name for a in sim._qadr]
    assert order == list(robot.joint_names)


def test_state_round_trip_in_pinocchio_conventions(solo):
    """q (quaternion x y z w) and v (base twist in the base frame) come back as set, and mean the
    same motion in both simulators: one physics step without contact moves both alike."""
    robot, rs = solo
    pb, mj = Simulation(rs, SimConfig()), MujocoSimulation(rs)
    q = pin.neutral(pb.model)
    q[:3] = [0.1, -0.2, 1.0]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)).coeffs()
    q[7:] = robot.nominal_posture
    v = np.random.default_rng(0).normal(size=pb.model.nv)
    mj.set_state(q, v)
    q_mj, v_mj = mj.get_state()
    assert np.allclose(q_mj, q, atol=1e-12) and np.allclose(v_mj, v, atol=1e-12)
    pb.set_state(q, v)
    for s in (pb, mj):
        s.step(np.zeros(robot.n_joints), 1)
    (q_pb, v_pb), (q_mj, v_mj) = pb.get_state(), mj.get_state()
    assert np.abs(q_pb - q_mj).max() < 1e-5 and np.abs(v_pb - v_mj).max() < 1e-2
    pb.close()


def test_randomisation_levers_act_as_pybullets(solo):
    """The levers the domain randomisation and the pushes pull: base mass, ground friction, base velocity."""
    robot, rs = solo
    pb, mj = Simulation(rs, SimConfig()), MujocoSimulation(rs)
    assert mj.base_mass == pytest.approx(pb.base_mass, rel=1e-9)
    mj.set_base_mass(mj.base_mass + 0.5)
    assert mj.mj_model.body_subtreemass[mj._base] == pytest.approx(robot.mass + 0.5, rel=1e-9)
    q = pin.neutral(mj.model)
    q[2], q[3:7] = 1.0, pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, 0.7)).coeffs()
    v = np.random.default_rng(1).normal(size=mj.model.nv)
    for s in (pb, mj):
        s.set_state(q, v)
        s.add_base_velocity(np.array([0.3, -0.2, 0.1]))
    assert np.abs(mj.get_state()[1] - pb.get_state()[1]).max() < 1e-6
    mj.set_ground_friction(0.4)
    assert np.all(mj.mj_model.geom_friction[:, 0] == 0.4)
    pb.close()


def test_standing_under_pd_agrees_with_pybullet(solo):
    """Solo on its four feet at its PD posture, zero velocity: 1 s of PD holds it up in both
    simulators, its base heights within 3 mm (the contact's penetration and the PD sag), its foot
    forces each carrying a quarter of the weight."""
    robot, rs = solo
    sims = [Simulation(rs, SimConfig()), MujocoSimulation(rs), MujocoSimulation(rs, mujoco_defaults())]
    q = pin.neutral(sims[0].model)
    q[7:] = robot.nominal_posture
    q[2] = -sims[0].foot_clearance(q)
    heights = []
    for s in sims:
        s.set_state(q, np.zeros(s.model.nv))
        for _ in range(200):
            s.step_pd(robot.nominal_posture, robot.pd.kp, robot.pd.kd, robot.limits.torque, 5)
        z = s.get_state()[0][2]
        assert z > 0.95 * q[2]
        touching, force = s.foot_contacts()
        assert touching.all() and force == pytest.approx(np.full(4, robot.mass * 9.81 / 4), rel=0.02)
        heights.append(z)
    assert abs(heights[1] - heights[0]) < 3e-3 and abs(heights[2] - heights[0]) < 6e-3
    sims[0].close()


def test_split_runs_finer_mujoco_steps_over_the_same_time(solo):
    """``split=k``: the MuJoCo timestep is physics_dt / k and a physics step advances physics_dt; in
    flight the split simulation follows the unsplit one to the integration error."""
    robot, rs = solo
    one, four = MujocoSimulation(rs), MujocoSimulation(rs, MujocoConfig(split=4))
    assert four.mj_model.opt.timestep == pytest.approx(one.mj_model.opt.timestep / 4, rel=1e-12)
    q = pin.neutral(one.model)
    q[2], q[7:] = 1.0, robot.nominal_posture
    v = np.random.default_rng(2).normal(size=one.model.nv)
    for s in (one, four):
        s.set_state(q, v)
        s.step_pd(robot.nominal_posture, robot.pd.kp, robot.pd.kd, robot.limits.torque, 5)
    assert four.data.time == pytest.approx(one.data.time, rel=1e-12) and one.data.time == pytest.approx(0.005)
    (q1, v1), (q4, v4) = one.get_state(), four.get_state()
    assert np.abs(q4 - q1).max() < 1e-3 and 0 < np.abs(v4 - v1).max() < 3e-2


def test_observation_from_a_mujoco_state_is_pybullets():
    """The env's observation of a state is the same whichever simulator holds that state."""
    pb = make_env("solo", **DEFAULT_SOLO)
    mj = make_env("solo", sim=MujocoConfig(), **DEFAULT_SOLO)
    for seed in range(3):
        obs_pb, _ = pb.reset(seed=seed)
        obs_mj, _ = mj.reset(seed=seed)
        q, v = pb.sim.get_state()
        mj.sim.set_state(q, v)
        q_mj, v_mj = mj.sim.get_state()
        assert np.abs(q_mj - q).max() < 1e-12 and np.abs(v_mj - v).max() < 1e-12
        assert np.array_equal(mj.sim.contacts(), pb.sim.contacts())
        a = pb._observe(q, v, pb.sim.contacts(), pb._step)[0]
        b = mj._observe(q_mj, v_mj, mj.sim.contacts(), mj._step)[0]
        assert np.array_equal(a, b) and np.abs(obs_mj - obs_pb).max() < 1e-6
    pb.close(), mj.close()


def test_mujoco_env_is_mirror_symmetric():
    """A mirrored start gives the mirrored observation, and mirrored actions the mirrored rollout
    (to the solver's tolerance: MuJoCo's iterative solver and no-slip pass are not exactly
    mirror-symmetric; the mirrored rollout's observations stay within 5e-3 of the mirror image
    over 30 steps, 1e-4 over the first 5)."""
    base = make_env("solo", sim=MujocoConfig(), epsilon=10.0, **DEFAULT_SOLO)
    sym = base.symmetry
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (30, base.action_space.shape[0]))

    def rollout(env, acts, **kw):
        obs = [env.reset(seed=4, **kw)[0]]
        for a in acts:
            obs.append(env.step(a)[0])
        return np.asarray(obs)

    ref = rollout(base, actions)
    for k, g in enumerate(sym.elements[1:], start=1):
        env = make_env("solo", sim=MujocoConfig(), epsilon=10.0,
                       **{**DEFAULT_SOLO, "speed": -0.96 if sym.flips_forward(g) else 0.96})
        mir = rollout(env, [sym.mirror_action(a, g) for a in actions], options={"mirror": g})
        assert np.abs(mir[0] - sym.mirror_obs(ref[0], g)).max() < 1e-6
        err = np.abs(mir - sym.mirror_obs(ref, g))
        assert err[:5].max() < 1e-4 and err.max() < 5e-3, sym.element_names[k]
        assert np.abs(mir - ref).max() > 1e-2  # a different trajectory
        env.close()
    base.close()


def test_bad_settings_and_simulator_are_one_line_errors(capsys):
    with pytest.raises(ValueError, match="unknown MuJoCo cone 'round'"):
        MujocoConfig(cone="round")
    with pytest.raises(ValueError, match="split must be a positive integer, got 0"):
        MujocoConfig(split=0)
    assert main(["eval", "no_such_run", "--simulator", "bullet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "symslip eval: error: unknown --simulator 'bullet'; valid: pybullet, mujoco"
