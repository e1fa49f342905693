"""SLIP-bounded locomotion environment (gymnasium + PyBullet) that carries its symmetry.

The env is assembled from the terms its :class:`~symslip.envs.config.EnvConfig` names
(:mod:`symslip.envs.terms`): a start (:mod:`~.terms.starts`), the observation fields with their
representations (:mod:`~.terms.observations`), the reward r = r_S · r_P and the factors of r_P
(:mod:`~.terms.rewards`, :mod:`~.terms.legs`), the space-time bound B and the contact rules
(:mod:`~.terms.terminations`), the gait clock's foot sets (:mod:`~.terms.gait`), the model and timing
drawn at every reset (:mod:`~.terms.randomisations`). Action a ∈ [−1, 1]^n: torques a·τ_max, or PD
joint targets (:data:`~symslip.envs.config.ACTIONS`), the applied torques clipped at ``env.torque_limit``.
"""
from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np

from symslip.envs.body import Body
from symslip.envs.config import EnvConfig
from symslip.envs.mujoco_sim import MujocoConfig, MujocoSimulation
from symslip.envs.simulation import SimConfig, Simulation
from symslip.envs.terms.gait import StanceSets
from symslip.envs.terms.observations import Observed, observation_layout, observation_terms
from symslip.envs.terms.rewards import PowerTorque
from symslip.envs.terms.starts import Start
from symslip.envs.terms.state import StepState
from symslip.envs.terms.terminations import fallen
from symslip.groups import Symmetry, analyse_robot, mirror_state
from symslip.robots import Robot, load_robot
from symslip.robots.capacity import leg_capacity
from symslip.slip import DEFAULT_APEX_HEIGHT, SlipParams, feasible_reference_params, make_bound, periodic_gait
from symslip.slip import reference as slip_reference


class LocomotionEnv(gym.Env):
    """A robot card running at a signed target speed inside a SLIP (or constant) space-time bound.

    ``config`` (default: the paper's task) says what the env does; ``speed`` and ``bound`` (the
    bound's kind), where given, replace the config's. ``env.curriculum`` says which of the config's
    contact rules a curriculum has switched off (:meth:`set_stance_bound`, :meth:`set_flight_bound`),
    ``env.bound.epsilon`` the bound's ε now (:meth:`set_epsilon`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, robot: str | Robot = "bolt", config: EnvConfig | None = None, *, speed: float | None = None,
                 bound: str | None = None, render_mode: str | None = None,
                 sim: SimConfig | MujocoConfig | None = None):
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        if not self.robot.feet:
            raise ValueError(f"robot {self.robot.name!r} declares no feet; the locomotion task needs them")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(config, EnvConfig | None):
            raise TypeError(f"config must be an EnvConfig (EnvConfig.from_flat(...) takes the flat fields), got {config!r}")
        config = config or EnvConfig()
        if speed is not None:
            config = replace(config, speed=float(speed))
        if bound is not None:
            terminations = config.terminations
            config = replace(config, terminations=replace(terminations, bound=replace(terminations.bound, kind=bound)))
        self.config, self.render_mode, self.dt = config, render_mode, 1.0 / config.control_hz
        if config.action == "pd" and self.robot.pd is None:
            raise ValueError(f"action 'pd' needs PD gains: robot card {self.robot.card_path or self.robot.name} "
                             f"has no field 'pd' (pd: {{kp, kd, action_scale}})")
        self._build_reference()
        rs = analyse_robot(self.robot)
        self.group = rs.group
        self.stance_sets = StanceSets(self.robot, rs.group) if config.gait else None
        self._obs_terms = [t for t in observation_terms(config.observation.fields, config.observation.clock)
                           if t.rep(rs.parts) is not None]
        self.layout = observation_layout(rs.group, rs.parts, self._obs_terms)
        self.symmetry = Symmetry(rs.group, self.layout, rs.action_layout(), rs.rejected)
        sim = sim or SimConfig(physics_dt=self.dt / config.substeps)  # a MujocoConfig: the same task in MuJoCo
        self.sim = MujocoSimulation(rs, sim) if isinstance(sim, MujocoConfig) else Simulation(rs, sim)
        self.model = self.sim.model
        if abs(self.sim.config.physics_dt * config.substeps - self.dt) > 1e-12:
            raise ValueError("sim.physics_dt * substeps must equal 1 / control_hz")
        self.body = Body(self.model, self.robot, self.sim.config.foot_radius)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.robot.n_joints,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float32)
        lim = self.robot.limits
        self._tau_max, self.qd_scale, self._power = lim.torque, 1.0 / lim.velocity, PowerTorque(lim)
        self.torque_limit = lim.torque  # the actuators' limit now (randomise_strength scales it)
        self._step, self._t, self._lead = 0, 0, 0  # the reference's step, the episode's, the leading side
        self.start = Start(self, config.start)
        self._start_step = self.start.apex_step
        self.reward_terms = {t.name: t.bind(self) for t in config.rewards.terms()}
        rules = config.terminations.rules()
        self._rules = [(t.name, t.violated, t.contact, t.bind(self)) for t in rules]
        self.curriculum = {t.name: True for t in rules}
        self.randomisers = {t.name: t.bind(self) for t in config.randomisation.terms()}

    def _build_reference(self) -> None:
        """The SLIP reference (one per robot, speed, dt: cached by symslip.slip, so resets never
        recompute it) and its bound. Episodes start in cycle 0, so the horizon covers one cycle more
        than an episode, and with ``randomise_push_rephase`` half a cycle more per push."""
        config, robot = self.config, self.robot
        k_rel, apex = config.reference.k_rel, config.reference.apex_height
        apex = DEFAULT_APEX_HEIGHT if apex is None else apex
        if config.reference.kind == "feasible":  # the SLIP orbit the robot's legs can best push (replaces k_rel)
            k_rel, apex = feasible_reference_params(robot.mass, robot.r0, robot.n_stance_legs, config.speed,
                                                    leg_capacity(robot))
        params = SlipParams(mass=robot.mass, r0=robot.r0, n_stance_legs=robot.n_stance_legs, k_rel=k_rel)
        period = periodic_gait(params, config.speed, apex_height=apex).period
        self.cycle_steps = int(np.ceil(period / self.dt))
        push, extra = config.randomisation.push, 0
        if push is not None and push.rephase:
            pushes = int(np.ceil(config.max_episode_steps / max(1, int(round(push.interval_s / self.dt)))))
            extra = pushes * (self.cycle_steps // 2 + 1)
        horizon = (config.max_episode_steps + self.cycle_steps + 1 + extra) * self.dt
        self.reference = slip_reference(params, config.speed, self.dt, horizon_s=horizon, apex_height=apex)
        self.apex_height = apex
        self.bound = make_bound(config.terminations.bound.kind, self.reference, config.terminations.bound.epsilon)

    def carrying(self, step: int) -> np.ndarray:
        """1.0 for each foot of the set that carries the stance of ``step``'s SLIP cycle."""
        return self.stance_sets.carrying(self.reference.cycle[step], self._lead)

    def rephase(self, s_G: np.ndarray) -> None:
        """Re-phase the reference's clock: its step becomes the one within half a cycle of it whose
        bound centre is nearest the CoM state s_G (:meth:`symslip.slip.bound._Bound.nearest`)."""
        half = self.cycle_steps // 2
        self._step = self.bound.nearest(s_G, self._step - half, self._step + half)

    def set_epsilon(self, epsilon: float) -> None:
        """Rescale the bound (its curriculum); takes effect at the next check."""
        self.bound = self.bound.with_epsilon(epsilon)

    def set_stance_bound(self, on: bool) -> None:
        """Switch the config's stance bound off or on (its curriculum); takes effect at the next step."""
        self._switch("stance_bound", on)

    def set_flight_bound(self, on: bool) -> None:
        """Switch the config's flight bound off or on (its curriculum); takes effect at the next step."""
        self._switch("flight_bound", on)

    def set_pushes(self, on: bool) -> None:
        """Give the episodes drawn from the next reset on their training pushes or none (the pushes'
        curriculum, ``randomise_push_from``); the env's RNG draws them either way, so every other draw of an
        episode is the same."""
        push = self.randomisers.get("randomise_push")
        if push is None:
            raise ValueError("set_pushes: the env's config has no randomise_push (a curriculum switches a "
                             "randomisation the task has)")
        push.active = bool(on)

    def _switch(self, rule: str, on: bool) -> None:
        if rule not in self.curriculum:
            raise ValueError(f"set_{rule}: the env's config has no {rule} (a curriculum switches a rule of the task)")
        self.curriculum[rule] = bool(on)

    def _observe(self, q: np.ndarray, v: np.ndarray, contacts: np.ndarray, step: int,
                 carrying: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The observation (its terms' values in the layout's order) and the CoM state s_G."""
        if carrying is None and self.stance_sets is not None:
            carrying = self.carrying(step)
        s_G, h_B, R = self.body.centroidal(q, v)
        seen = Observed(s_G, h_B, R, q, v, step, self.reference.phase[step], contacts, carrying)
        obs = np.concatenate([t.value(self, seen) for t in self._obs_terms])
        return obs.astype(np.float32), s_G

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start as the config's start term says. ``options={"mirror": g}`` starts in the exact mirror
        image of the start that ``reset(seed=seed)`` gives in the env whose speed is this one's
        mirrored (for the transversal reflection: the env at −speed)."""
        super().reset(seed=seed)
        g = (options or {}).get("mirror")
        steps = self.start.steps
        if len(steps) > 1:
            self._start_step = int(steps[self.np_random.integers(len(steps))])
        lead = 0
        if self.stance_sets is not None:  # the leading side, mirrored with the start
            lead = self._lead = int(self.np_random.integers(2))
            if g is not None and self.stance_sets.swaps[self.group.index(g)]:
                self._lead = 1 - self._lead
        s_S = self.reference.state[self._start_step]
        if g is None:
            q, v = self.start.state(self.np_random, self._start_step, s_S, np.eye(3), lead)
        else:
            k = self.group.index(g)
            R = self.group.base_matrix(k)
            q, v = self.start.state(self.np_random, self._start_step, np.kron(np.eye(2), R) @ s_S, R, lead)
            q, v = mirror_state(self.model, R, *self.group.joint_map(k, self.robot.n_joints), q, v)
        R = np.eye(3) if g is None else self.group.base_matrix(self.group.index(g))
        for randomiser in self.randomisers.values():  # the model of the episode, mirrored with its start
            randomiser.reset(self.np_random, R)
        self.sim.set_state(q, v)
        self._step, self._t = self._start_step, 0
        obs, s_G = self._observe(q, v, self.sim.contacts(), self._step)
        return obs, {"com_state": s_G, "reference_state": self.reference.state[self._step].copy(),
                     "reference_grf": self.reference.grf[self._step].copy()}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}")
        a = np.clip(a, -1.0, 1.0)
        t = self._t
        for randomiser in self.randomisers.values():
            a = randomiser.action(a)
            randomiser.before_step(t)
        if self.config.action == "pd":
            pd = self.robot.pd
            target = self.robot.nominal_posture + pd.action_scale * a
            tau = self.sim.step_pd(target, pd.kp, pd.kd, self.torque_limit, self.config.substeps)
        else:
            tau = np.clip(a * self._tau_max, -self.torque_limit, self.torque_limit)
            self.sim.step(tau, self.config.substeps)
        self._step += 1
        self._t += 1
        q, v = self.sim.get_state()
        contacts, forces = self.sim.foot_contacts()
        if any(r.rephase(t) for r in self.randomisers.values()):  # a push's grace ends: rejoin the orbit
            self.rephase(self.body.centroidal(q, v)[0])
        carrying = None if self.stance_sets is None else self.carrying(self._step)
        obs, s_G = self._observe(q, v, contacts, self._step, carrying)
        widening = max((r.widening(t) for r in self.randomisers.values()), default=1.0)
        bound = self.bound if widening == 1.0 else self.bound.with_epsilon(self.bound.epsilon * widening)
        check = bound.check(s_G, self._step)  # a push's recovery may widen it
        qd = v[6:]
        r_P = self._power(tau, qd)
        inside, violated = check.inside, check.violated
        if any(r.excused(t) for r in self.randomisers.values()):  # a push's grace: the bound unchecked
            inside, violated = True, ()
        off_down = 0.0 if carrying is None else float((1.0 - carrying) @ contacts)  # the off set's feet down
        state = StepState(self._step, q, contacts, carrying, off_down)
        for term in self.reward_terms.values():
            r_P = term(r_P, state)
        rules_excused = any(r.excused_rules(t) for r in self.randomisers.values())
        for name, dimension, contact, fails in self._rules:
            if self.curriculum[name] and not (contact and rules_excused) and fails(state):
                inside, violated = False, (*violated, dimension)
        if any(r.falls_end(t) for r in self.randomisers.values()) and fallen(q, self.robot.r0):
            inside, violated = False, (*violated, "fall")
        truncated = self._t >= self.config.max_episode_steps
        info = {"com_state": s_G, "reference_state": self.reference.state[self._step].copy(),
                "reference_in_stance": self.reference.in_stance_at(self._step), "violated": violated,
                "reference_grf": self.reference.grf[self._step].copy(), "contacts": contacts, "foot_force_z": forces,
                "torque": tau, "joint_velocity": qd, "power": float(np.sum(np.abs(tau * qd)))}
        if carrying is not None:
            info["carrying"] = carrying
        return obs, float(r_P) if inside else 0.0, not inside, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        q, _ = self.sim.get_state()
        target = np.array([q[0], q[1], max(q[2] - 0.1, 0.1)])
        return self.sim.render(target)

    def close(self):
        self.sim.close()
