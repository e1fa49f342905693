"""MuJoCo simulation of a robot card with the interface of :class:`symslip.envs.simulation.Simulation`.

It loads the same simulation URDF that PyBullet gets (:func:`~symslip.envs.simulation.simulation_urdf`:
group-averaged inertials, sphere collisions), adds a free base joint and a ground plane, and
speaks pinocchio's conventions: q = (base position, quaternion x y z w, joints), v = (base linear
and angular velocity in the base frame, joints). MuJoCo's free joint stores the quaternion w x y z
and the linear velocity in the world frame; :meth:`MujocoSimulation.get_state` and
:meth:`~MujocoSimulation.set_state` convert. Only robot–ground contacts exist (PyBullet does not
collide a body's own links either). ``LocomotionEnv(robot, config, sim=MujocoConfig(...))`` runs
the env on it.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from symslip.groups import RobotSymmetry
from symslip.envs.simulation import FootQueries, simulation_urdf

CONES = ("pyramidal", "elliptic")
INTEGRATORS = ("euler", "implicitfast", "rk4")
PYBULLET_TOUCH_DISTANCE = 6.3e-4
"""Gap [m] below which PyBullet reports a foot–ground contact point (measured: a foot sphere
0.63 mm above the plane is reported touching with zero force, 0.64 mm above it is not)."""


@dataclass(frozen=True)
class MujocoConfig:
    """Physics settings. The defaults are those that make MuJoCo agree best with the PyBullet
    simulation on the default policies (experiments/results/mujoco/): a stiff contact, its solref
    time constant ``timeconst`` 2 ms (two physics steps, MuJoCo's recommended minimum; its default
    20 ms lets a foot sink 15–20 mm, about its radius, where PyBullet's sinks < 0.4 mm), the
    elliptic friction cone and the no-slip pass (MuJoCo's soft friction, the pyramidal cone's the
    most, lets loaded feet creep at 10–40 mm/s where PyBullet's stick at ~3 mm/s, and Solo's trot
    drifts out of the bound's lateral band). A foot is reported touching
    within :data:`PYBULLET_TOUCH_DISTANCE`, as PyBullet reports it. ``split`` runs each physics step
    as that many MuJoCo steps: ``split=4`` brings Bolt's SLIP-bound count to PyBullet's, ``split=4,
    dampratio=2`` Solo's nearest (docs/robustness.md). :func:`mujoco_defaults` gives MuJoCo's own
    contact settings."""

    physics_dt: float = 1.0 / 1000.0
    foot_radius: float = 0.017
    friction: float = 1.0
    gravity: float = 9.81
    timeconst: float = 0.002  # solref[0] [s]
    dampratio: float = 1.0  # solref[1]
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    cone: str = "elliptic"
    integrator: str = "euler"
    iterations: int = 100
    noslip_iterations: int = 10  # MuJoCo's no-slip pass (0: off, soft friction that lets stance feet creep)
    impratio: float = 1.0  # friction-to-normal impedance ratio (> 1: harder friction; elliptic cone only)
    touch_distance: float = PYBULLET_TOUCH_DISTANCE
    split: int = 1  # MuJoCo steps per physics step (timestep physics_dt / split; torques held over them)

    def __post_init__(self):
        for name, value, valid in (("cone", self.cone, CONES), ("integrator", self.integrator, INTEGRATORS)):
            if value not in valid:
                raise ValueError(f"unknown MuJoCo {name} {value!r}; valid: {', '.join(valid)}")
        if not (self.physics_dt > 0 and self.timeconst > 0 and self.touch_distance >= 0):
            raise ValueError("physics_dt and timeconst must be > 0 and touch_distance >= 0")
        if not (isinstance(self.split, int) and self.split >= 1):
            raise ValueError(f"split must be a positive integer, got {self.split!r}")


def mujoco_defaults(config: MujocoConfig = MujocoConfig()) -> MujocoConfig:
    """``config`` with MuJoCo's own contact settings (solref 20 ms, the pyramidal cone, no no-slip
    pass, a foot touching only when it penetrates), the alternative measured beside the defaults."""
    return replace(config, timeconst=0.02, dampratio=1.0, solimp=(0.9, 0.95, 0.001, 0.5, 2.0), cone="pyramidal",
                   noslip_iterations=0, impratio=1.0, touch_distance=0.0)


def mujoco_xml(urdf: str) -> str:
    """The simulation URDF with visuals dropped, named collisions and MuJoCo's compiler extension
    (no fusing of fixed links, inertials as written)."""
    root = ET.parse(urdf).getroot()
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for k, col in enumerate(link.findall("collision")):
            col.set("name", f"{link.get('name')}/{k}")
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false",
                  inertiafromgeom="false", angle="radian", strippath="false")
    return ET.tostring(root, encoding="unicode")


class MujocoSimulation(FootQueries):
    """A robot in its own MuJoCo model; state in pinocchio conventions (base-link frame)."""

    def __init__(self, rs: RobotSymmetry, config: MujocoConfig = MujocoConfig()):
        import mujoco

        self._mj = mujoco
        robot = rs.robot
        self.robot, self.config = robot, config
        self.urdf = simulation_urdf(rs, config.foot_radius)
        self.model = pin.buildModelFromUrdf(str(self.urdf), pin.JointModelFreeFlyer())
        spec = mujoco.MjSpec.from_string(mujoco_xml(str(self.urdf)))
        base = spec.worldbody.first_body()
        base.add_freejoint()
        for joint in spec.joints:  # PyBullet's joints are unlimited (limits set to ±1e3)
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.damping, joint.armature, joint.frictionloss = 0.0, 0.0, 0.0
        solref, margin = [config.timeconst, config.dampratio], config.touch_distance
        for geom in spec.geoms:
            geom.contype, geom.conaffinity, geom.condim = 1, 0, 3
            geom.friction = [config.friction, 0.0, 0.0]
            geom.solref, geom.solimp, geom.margin, geom.gap = solref, list(config.solimp), margin, margin
        plane = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], name="ground")
        plane.contype, plane.conaffinity, plane.condim = 0, 1, 3
        plane.friction, plane.solref, plane.solimp = [config.friction, 0.0, 0.0], solref, list(config.solimp)
        opt = spec.option
        opt.timestep, opt.gravity = config.physics_dt / config.split, [0.0, 0.0, -config.gravity]
        opt.iterations = config.iterations
        opt.noslip_iterations, opt.impratio = config.noslip_iterations, config.impratio
        opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[config.cone]
        opt.integrator = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                          "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}[config.integrator]
        self.mj_model = spec.compile()
        self.data = mujoco.MjData(self.mj_model)
        m = self.mj_model
        missing = [j for j in robot.joint_names if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) < 0]
        if missing:
            raise ValueError(f"MuJoCo model of {robot.name} lacks joints {missing}")
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joint_names]
        self._qadr = np.array([m.jnt_qposadr[i] for i in ids])
        self._dadr = np.array([m.jnt_dofadr[i] for i in ids])
        self.ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        foot_bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in robot.feet]
        self._foot_of_geom = {g: k for k, b in enumerate(foot_bodies) for g in range(m.ngeom) if m.geom_bodyid[g] == b}
        self._force = np.zeros(6)
        self._base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, base.name)
        self.base_mass = float(m.body_mass[self._base])  # the nominal base mass [kg]

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the full state from pinocchio (q, v); contacts are then those of the new state."""
        d = self.data
        self._mj.mj_resetData(self.mj_model, d)
        R = pin.Quaternion(np.asarray(q[3:7])).toRotationMatrix()
        d.qpos[:3] = q[:3]
        d.qpos[3:7] = [q[6], q[3], q[4], q[5]]
        d.qpos[self._qadr] = q[7:]
        d.qvel[:3] = R @ v[:3]
        d.qvel[3:6] = v[3:6]
        d.qvel[self._dadr] = v[6:]
        self._mj.mj_forward(self.mj_model, d)

    def get_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) of the current MuJoCo state."""
        d = self.data
        w, x, y, z = d.qpos[3:7] / np.linalg.norm(d.qpos[3:7])
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        q = np.concatenate([d.qpos[:3], [x, y, z, w], d.qpos[self._qadr]])
        v = np.concatenate([R.T @ d.qvel[:3], d.qvel[3:6], d.qvel[self._dadr]])
        return q, v

    def set_base_mass(self, mass: float) -> None:
        """The simulated base's mass [kg]; its CoM and inertia stay (a point load at its CoM)."""
        self.mj_model.body_mass[self._base] = mass
        self._mj.mj_setConst(self.mj_model, self.data)  # the subtree masses the CoM computations use

    def set_ground_friction(self, friction: float) -> None:
        """The ground's friction coefficient (MuJoCo takes the larger of the two geoms'; the robot's
        are set to the ground's, so both change)."""
        self.mj_model.geom_friction[:, 0] = friction

    def add_base_velocity(self, dv: np.ndarray) -> None:
        """Change the base's world linear velocity by ``dv`` [m/s] (every link and the CoM gain it)."""
        self.data.qvel[:3] += dv
        self._mj.mj_forward(self.mj_model, self.data)

    def step(self, torque: np.ndarray, substeps: int) -> None:
        d = self.data
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._dadr] = torque
        for _ in range(substeps * self.config.split):
            self._mj.mj_step(self.mj_model, d)

    def step_pd(self, target: np.ndarray, kp: np.ndarray, kd: np.ndarray, tau_max: np.ndarray,
                substeps: int) -> np.ndarray:
        """Joint PD tracking of ``target`` at the physics rate, as PyBullet's: before every substep
        τ = clip(kp (q* − q) − kd q̇, ±τ_max) is applied. Returns the mean applied τ."""
        d, total = self.data, np.zeros(len(target))
        d.qfrc_applied[:] = 0.0
        for _ in range(substeps):
            tau = np.clip(kp * (target - d.qpos[self._qadr]) - kd * d.qvel[self._dadr], -tau_max, tau_max)
            d.qfrc_applied[self._dadr] = tau
            for _ in range(self.config.split):
                self._mj.mj_step(self.mj_model, d)
            total += tau
        return total / substeps

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per foot: 1.0 when within ``touch_distance`` of the ground, and the ground's normal force
        on it [N] (summed over its contacts, at the last physics step)."""
        n = len(self.robot.feet)
        touching, force = np.zeros(n), np.zeros(n)
        m, d = self.mj_model, self.data
        for i in range(d.ncon):
            c = d.contact[i]
            k = self._foot_of_geom.get(c.geom2 if c.geom1 == self.ground else c.geom1)
            if k is None or c.dist > self.config.touch_distance:
                continue
            touching[k] = 1.0
            if c.efc_address >= 0:
                self._mj.mj_contactForce(m, d, i, self._force)
                force[k] += self._force[0]
        return touching, force

    def render(self, target: np.ndarray, width: int = 480, height: int = 360) -> np.ndarray:
        raise ValueError("the MuJoCo simulation does not render (its model drops the visual meshes); "
                         "render the policy in PyBullet")

    def close(self) -> None:
        pass


def mujoco_env_factory(settings: MujocoConfig | None = None):
    """An env factory (``make(config, render_mode=None)``, as
    :func:`symslip.sac.trainer.make_config_env`) that builds the config's env on MuJoCo with
    ``settings`` (default :class:`MujocoConfig`), its physics step 1 / (control_hz · substeps)."""
    def make(config, render_mode: str | None = None):
        from symslip.envs import EnvConfig, make_env

        flat = {name: getattr(config, name) for name in EnvConfig.flat_fields() if hasattr(config, name)}
        task = EnvConfig.from_flat(**flat, **config.env_kwargs)
        sim = replace(settings or MujocoConfig(), physics_dt=1.0 / (task.control_hz * task.substeps))
        return make_env(config.robot, render_mode=render_mode, sim=sim, **flat, **config.env_kwargs)
    return make
