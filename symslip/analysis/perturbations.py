"""Named perturbations of a symslip locomotion env, applied in PyBullet from outside the env.

Each perturbation is a small class with its name, unit, valid magnitude range and hooks that a
:class:`Perturbed` gymnasium wrapper calls around ``env.step``: once when it is built
(:meth:`Perturbation.setup`: the model and the ground), at every reset, on the action before the
step (latency), before the step (pushes) and on the observation after it (sensor noise). The env
itself is not changed: everything reaches the PyBullet client and body through the env's
simulation object (:func:`simulation`, the one place that does), and the torque limit through the
env's. Payload, friction, torque limit, latency and pushes are the same physical changes as the
training-time randomisations (:mod:`symslip.envs.terms.randomisations`), made by the same code.

- ``push_x``, ``push_y``: the base's velocity changed by Δv [m/s] (world x: sagittal, forward
  positive; world y: lateral, left positive) at ``push_step`` plus a uniformly drawn offset within
  one SLIP cycle (a random phase of the cycle), and every ``push_every_s`` after that where given.
  Only the base's velocity changes and the joint velocities are relative to it, so every link, and
  the CoM, gains Δv: an impulse of m·Δv [N s] with m the robot's mass.
- ``payload``: the base's mass raised by the magnitude [% of the robot's mass]; its inertia and
  CoM stay (a point load at the base's CoM; negative: a lighter base). The policy's observation still uses the nominal model.
- ``friction``: the ground's lateral friction coefficient (Bullet multiplies the two bodies'
  coefficients; the robot's are 1).
- ``torque_limit``: every joint's torque limit lowered by the magnitude [%].
- ``joint_damping``: viscous joint damping [N m s / rad] on every joint (the card's PD kd is 0.2).
- ``restitution``: the feet's coefficient of restitution against the ground (0: the nominal).
- ``latency``: the action applied k control steps late (the first k steps apply a = 0, the nominal posture).
- ``obs_noise``: Gaussian noise on every observation entry, its standard deviation the magnitude
  times its field's range (max − min over an unperturbed rollout: :func:`field_ranges`).
- ``rough_ground``: a Gaussian heightfield of the given RMS height [m] and ``correlation_length``
  [m], redrawn every episode, from GROUND_START_X on (flat before it, so the start is nominal).
- ``step_height``: the ground raised (positive) or lowered (negative) by the magnitude [m] from
  GROUND_START_X on.

The ground perturbations do not move the SLIP bound: its z reference stays the flat-ground one,
so a step of more than ε·r0/4 leaves the bound's z band for good and rough ground moves the CoM
through it; the fall criterion (:func:`fallen`, base height measured above the local ground) is
what counts for them.
"""
from __future__ import annotations

import inspect
from functools import partial

import gymnasium as gym
import numpy as np

from symslip.envs.terms.randomisations import ActionDelay, load_base, scale_torque_limit
from symslip.envs.terms.terminations import FALL_CAUSES, FALL_HEIGHT, FALL_TILT
from symslip.envs.terms.terminations import fall_cause as _fall_cause

GROUND_START_X = 1.5
"""Ground perturbations begin this far along world x [m] (the robots start near x = 0 and reach it at ~1.5 s)."""
GROUND_CELL = 0.02
"""Heightfield grid spacing [m]."""
GROUND_EXTENT = ((-2.0, 10.0), (-3.0, 3.0))
"""Heightfield extent in world x and y [m]; a floor plane half a metre below catches what leaves it."""
PUSH_STEP = 300
"""Default control step of a push (plus a random phase of the SLIP cycle)."""


def simulation(env: gym.Env):
    """The :class:`symslip.envs.simulation.Simulation` behind a symslip env: its ``client``, ``body``,
    ``plane``, ``feet``, ``joints``, ``robot`` and step methods are all a perturbation touches."""
    return env.unwrapped.sim


def _replace_ground(sim, body: int) -> None:
    """Make ``body`` the ground whose contacts the simulation reports as foot contacts."""
    import pybullet

    sim.plane = body
    sim._contact_points = partial(pybullet.getContactPoints, sim.body, body, physicsClientId=sim.client._client)


def robot_mass(sim) -> float:
    """The simulated robot's total mass [kg] (PyBullet's link masses)."""
    c = sim.client
    return float(sum(c.getDynamicsInfo(sim.body, j)[0] for j in range(-1, c.getNumJoints(sim.body))))


def base_pose(sim) -> tuple[np.ndarray, np.ndarray]:
    """Base-frame position and roll-pitch-yaw [rad] (from the simulation's pinocchio state, so any
    simulation with ``get_state`` will do)."""
    import pinocchio as pin

    q, _ = sim.get_state()
    return q[:3].copy(), pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())


def fall_cause(sim, ground_height: float = 0.0, pose: tuple[np.ndarray, np.ndarray] | None = None) -> str | None:
    """How the robot has fallen (the env's criterion, :func:`symslip.envs.terms.terminations.fall_cause`:
    ``"height"``, ``"pitch"``, ``"roll"`` or None) with its base height measured above ``ground_height``
    and pinocchio's roll and pitch. ``pose``: the :func:`base_pose` already read at this state."""
    pos, rpy = base_pose(sim) if pose is None else pose
    return _fall_cause(pos[2] - ground_height, rpy[0], rpy[1], sim.robot.r0)


def fallen(sim, ground_height: float = 0.0) -> bool:
    """Base below FALL_HEIGHT·r0 above the ground, or roll or pitch beyond FALL_TILT."""
    return fall_cause(sim, ground_height) is not None


class Perturbation:
    """A named perturbation of a given magnitude; subclasses override the hooks they need."""

    name: str = ""
    unit: str = ""
    low: float = 0.0
    high: float = 0.0
    nominal: float = 0.0  # the magnitude that changes nothing
    integer: bool = False

    def __init__(self, magnitude: float):
        self.magnitude = float(magnitude)

    def setup(self, env: gym.Env, sim) -> None:
        """Once, when the wrapper is built: change the model or the ground."""

    def reset(self, env: gym.Env, sim, rng: np.random.Generator) -> None:
        """At every reset, after the env's (``rng``: the episode's own draws)."""

    def action(self, a: np.ndarray) -> np.ndarray:
        """The action the env receives instead of ``a``."""
        return a

    def before_step(self, sim, t: int) -> None:
        """Before the env's ``t``-th step of the episode (0-based)."""

    def observe(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The observation the policy receives instead of ``obs``."""
        return obs

    def ground_height(self, x: float, y: float) -> float:
        """Ground height [m] under world (x, y)."""
        return 0.0

    def active(self, t: int, x: float) -> bool:
        """Does it act at episode step ``t`` with the base at world ``x``? (Default: from the start.)"""
        return True


class Push(Perturbation):
    unit = "m/s"
    low, high = -2.0, 2.0
    axis = 0

    def __init__(self, magnitude: float, push_step: int = PUSH_STEP, push_every_s: float | None = None):
        super().__init__(magnitude)
        if push_step < 0 or (push_every_s is not None and not push_every_s > 0):
            raise ValueError(f"push_step must be >= 0 and push_every_s > 0, got {push_step!r}, {push_every_s!r}")
        self.push_step, self.push_every_s = int(push_step), push_every_s
        self.steps: set[int] = set()
        self.first = self.push_step

    def reset(self, env, sim, rng):
        u = env.unwrapped
        cycle = max(1, int(round(u.reference.gait.period / u.dt)))
        self.first = self.push_step + int(rng.integers(cycle))
        every = None if self.push_every_s is None else max(1, int(round(self.push_every_s / u.dt)))
        last = u.config.max_episode_steps
        self.steps = {self.first} if every is None else set(range(self.first, last, every))

    def before_step(self, sim, t):
        if t in self.steps:
            sim.add_base_velocity(self.magnitude * np.eye(3)[self.axis])

    def active(self, t, x):
        return t >= self.first


class PushX(Push):
    name, axis = "push_x", 0


class PushY(Push):
    name, axis = "push_y", 1


class Payload(Perturbation):
    name, unit = "payload", "% of the robot's mass"
    low, high = -30.0, 100.0

    def setup(self, env, sim):
        load_base(sim, self.magnitude / 100.0 * robot_mass(sim))


class Friction(Perturbation):
    name, unit = "friction", "coefficient"
    low, high, nominal = 0.05, 2.0, 1.0

    def setup(self, env, sim):
        sim.set_ground_friction(self.magnitude)


class TorqueLimit(Perturbation):
    name, unit = "torque_limit", "% less"
    low, high = 0.0, 90.0

    def setup(self, env, sim):
        scale_torque_limit(env.unwrapped, 1.0 - self.magnitude / 100.0)


class JointDamping(Perturbation):
    name, unit = "joint_damping", "N m s/rad"
    low, high = 0.0, 1.0

    def setup(self, env, sim):
        for j in sim.joints:
            sim.client.changeDynamics(sim.body, j, jointDamping=self.magnitude)


class Restitution(Perturbation):
    name, unit = "restitution", "coefficient"
    low, high = 0.0, 1.0

    def setup(self, env, sim):
        sim.client.changeDynamics(sim.plane, -1, restitution=1.0)  # Bullet multiplies the two bodies' values
        for f in sim.feet:
            sim.client.changeDynamics(sim.body, f, restitution=self.magnitude)


class Latency(Perturbation):
    name, unit = "latency", "control steps"
    low, high, integer = 0, 3, True

    def reset(self, env, sim, rng):
        self.delay = ActionDelay(int(self.magnitude), env.action_space.shape)

    def action(self, a):
        return self.delay(a)


class ObservationNoise(Perturbation):
    name, unit = "obs_noise", "fraction of each field's range"
    low, high = 0.0, 1.0

    def __init__(self, magnitude, scale: np.ndarray | None = None):
        super().__init__(magnitude)
        if scale is None:
            raise ValueError("obs_noise needs each observation field's range (field_ranges of an unperturbed rollout)")
        self.scale = np.asarray(scale, dtype=np.float64)

    def observe(self, obs, rng):
        return (obs + self.magnitude * self.scale * rng.standard_normal(obs.shape)).astype(obs.dtype)


class Ground(Perturbation):
    """A heightfield ground from GROUND_START_X on; subclasses give its height map."""

    def setup(self, env, sim):
        import pybullet

        c = sim.client
        (x0, x1), (y0, y1) = GROUND_EXTENT
        self.x = np.arange(x0, x1 + 1e-9, GROUND_CELL)
        self.y = np.arange(y0, y1 + 1e-9, GROUND_CELL)
        self.floor = sim.plane
        c.resetBasePositionAndOrientation(self.floor, [0.0, 0.0, -0.5], [0.0, 0.0, 0.0, 1.0])
        self.friction = c.getDynamicsInfo(self.floor, -1)[1]
        self.body, self.shape, self.heights = None, None, np.zeros((len(self.y), len(self.x)))
        self._pybullet = pybullet

    def heights_for(self, rng: np.random.Generator) -> np.ndarray:
        """(len(y), len(x)) heights [m] of one episode."""
        raise NotImplementedError

    def reset(self, env, sim, rng):
        heights = self.heights_for(rng) * (self.x >= GROUND_START_X)[None, :]
        if self.body is not None and np.array_equal(heights, self.heights):
            return
        p, c = self._pybullet, sim.client
        self.heights = heights
        if self.body is not None:
            c.removeBody(self.body)
        # PyBullet centres a heightfield between its lowest and highest points.
        self.shape = c.createCollisionShape(p.GEOM_HEIGHTFIELD, meshScale=[GROUND_CELL, GROUND_CELL, 1.0],
                                            heightfieldData=heights.ravel().tolist(),
                                            numHeightfieldRows=len(self.x), numHeightfieldColumns=len(self.y))
        centre = [0.5 * (self.x[0] + self.x[-1]), 0.5 * (self.y[0] + self.y[-1]),
                  0.5 * (heights.min() + heights.max())]
        self.body = c.createMultiBody(0, self.shape, basePosition=centre)
        c.changeDynamics(self.body, -1, lateralFriction=self.friction, restitution=0.0)
        _replace_ground(sim, self.body)

    def active(self, t, x):
        return x >= GROUND_START_X

    def ground_height(self, x, y):
        i = int(np.clip(round((y - self.y[0]) / GROUND_CELL), 0, len(self.y) - 1))
        j = int(np.clip(round((x - self.x[0]) / GROUND_CELL), 0, len(self.x) - 1))
        return float(self.heights[i, j])


class RoughGround(Ground):
    name, unit = "rough_ground", "m RMS"
    low, high = 0.0, 0.05

    def __init__(self, magnitude, correlation_length: float = 0.1):
        super().__init__(magnitude)
        if not correlation_length >= GROUND_CELL:
            raise ValueError(f"correlation_length must be at least the grid's {GROUND_CELL} m, got {correlation_length!r}")
        self.correlation_length = float(correlation_length)

    def heights_for(self, rng):
        """White noise smoothed by a Gaussian of σ = ℓ/2 (autocorrelation exp(−d²/ℓ²)), scaled to the RMS."""
        from scipy.ndimage import gaussian_filter

        h = gaussian_filter(rng.standard_normal((len(self.y), len(self.x))), 0.5 * self.correlation_length / GROUND_CELL)
        rms = float(np.sqrt(np.mean(h * h)))
        return h * (self.magnitude / rms) if rms > 0 else h


class StepHeight(Ground):
    name, unit = "step_height", "m"
    low, high = -0.1, 0.1

    def heights_for(self, rng):
        return np.full((len(self.y), len(self.x)), self.magnitude)


PERTURBATIONS: dict[str, type[Perturbation]] = {cls.name: cls for cls in (
    PushX, PushY, Payload, Friction, TorqueLimit, JointDamping, Restitution, Latency, ObservationNoise,
    RoughGround, StepHeight)}
"""Every perturbation by name."""


def describe_perturbations() -> str:
    """``name [low, high] unit`` for every perturbation, comma-separated (for error messages)."""
    return ", ".join(f"{n} [{c.low:g}, {c.high:g}] {c.unit}" for n, c in PERTURBATIONS.items())


def check_magnitude(name: str, magnitude: float) -> float:
    """``magnitude`` as a float, or a one-line ValueError naming the valid perturbations or range."""
    cls = PERTURBATIONS.get(name)
    if cls is None:
        raise ValueError(f"unknown perturbation {name!r}; valid: {describe_perturbations()}")
    m = float(magnitude)
    if not (np.isfinite(m) and cls.low <= m <= cls.high) or (cls.integer and m != int(m)):
        kind = "an integer " if cls.integer else ""
        raise ValueError(f"{name} magnitude {magnitude!r} is out of range: {kind}in [{cls.low:g}, {cls.high:g}] {cls.unit}")
    return m


def parse_perturbation(text: str) -> tuple[str, list[float]]:
    """``NAME=MAG[,MAG...]`` → (name, magnitudes), each checked (:func:`check_magnitude`)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise ValueError(f"--perturb {text!r}: expected NAME=MAG[,MAG...]; valid: {describe_perturbations()}")
    mags = []
    for v in values.split(","):
        try:
            mags.append(float(v))
        except ValueError:
            raise ValueError(f"--perturb {text!r}: magnitude {v.strip()!r} is not a number") from None
    return name, [check_magnitude(name, m) for m in mags]


def make_perturbation(name: str, magnitude: float, **options) -> Perturbation:
    """The perturbation ``name`` at ``magnitude`` (checked); ``options`` go to those that take them
    (pushes: ``push_step``, ``push_every_s``; rough_ground: ``correlation_length``; obs_noise: ``scale``)."""
    cls = PERTURBATIONS.get(name)
    m = check_magnitude(name, magnitude)
    accepted = inspect.signature(cls.__init__).parameters
    return cls(m, **{k: v for k, v in options.items() if k in accepted and v is not None})


class Perturbed(gym.Wrapper):
    """A symslip env under one perturbation; after every step ``info["fallen"]`` (:func:`fallen`),
    ``info["ground_height"]`` under the base and ``info["perturbed"]`` (:meth:`Perturbation.active`),
    and the episode ends (``terminated``) on a fall. ``seed``: the perturbation's own draws (push phases,
    noise, ground), re-seeded at every ``reset(seed=s)`` from (seed, s), so a start gives the same
    perturbation whatever ran before."""

    def __init__(self, env: gym.Env, perturbation: Perturbation, seed: int = 0):
        super().__init__(env)
        self.perturbation, self.seed = perturbation, int(seed)
        self.sim = simulation(env)
        self.rng = np.random.default_rng(self.seed)
        self.t = 0
        perturbation.setup(env, self.sim)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.rng = np.random.default_rng([self.seed, 0 if seed is None else int(seed)])
        self.perturbation.reset(self.env, self.sim, self.rng)
        self.t = 0
        return self.perturbation.observe(obs, self.rng), info

    def step(self, action):
        p = self.perturbation
        a = p.action(np.asarray(action))
        p.before_step(self.sim, self.t)
        obs, reward, terminated, truncated, info = self.env.step(a)
        self.t += 1
        pos = self.sim.get_state()[0]
        ground = p.ground_height(float(pos[0]), float(pos[1]))
        info["fallen"] = fallen(self.sim, ground)
        info["ground_height"] = ground
        info["perturbed"] = p.active(self.t - 1, float(pos[0]))
        return p.observe(obs, self.rng), reward, terminated or info["fallen"], truncated, info
