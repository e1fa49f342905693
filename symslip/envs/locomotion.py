"""SLIP-bounded locomotion environment (gymnasium + PyBullet) that carries its symmetry.

Observation (typed by :meth:`RobotSymmetry.locomotion_layout`):
``[h_G (base frame), z_G, R_B (6D), q, cos φ, sin φ, ẋ_des − ẋ_G, foot contacts]``, with
h_G = A_G(q) q̇ from pinocchio's centroidal momentum matrix; ``observation="joint_velocity"``
appends q̇ / q̇_max (a field with the joints' representation, so mirroring stays derived), and
``observation="lateral"`` also the lateral CoM offset y_G − y_S from the bound's centre (the bound
limits it, but the paper's observation does not contain it, so lateral drift is unobservable).
Action a ∈ [−1, 1]^n: ``action="torque"`` (paper) scales the torque limits; ``action="pd"`` sets
joint targets q* = posture + s·a tracked by the card's PD gains at the physics rate, torques
still clipped at the limits. Reward r = r_S · r_P with r_S ∈ {0, 1} survival inside the
space-time bound and r_P = (1 − ‖τ∘q̇‖ / ‖τ_max∘q̇_max‖)(1 − ‖τ‖ / ‖τ_max‖) (each factor clipped
at 0; τ the mean torque applied over the control step). Episodes start at the reference apex
(``start="apex"``, paper) or at a uniformly drawn flight step of the first cycle where the
nominal posture's feet clear the ground (``start="flight"``; the apex alone when none does), or at
such a step from a wide random posture (``start="wide"``: joint noise ≥ WIDE_START_NOISE, redrawn
until the feet clear the ground), so that the policy meets touch-downs from the tucked swing-leg
postures its own stride leaves behind, not only from the nominal posture; or mid-stride
(``start="stance"``, a gait lever: needs the card's ``alternating_stances``): at a stance step of
cycle 0 with the carrying set's feet on the ground where the SLIP leg puts its foot and the other
legs in a random swing posture (:meth:`LocomotionEnv._stance_state`); or in flight in the card's
``stride_posture`` (``start="stride"``): the carrying set tucked forward to land, the other set
trailing after its push-off, mirrored for the other leading side, so that the first touch-down is
the hand-over from one stance set to the other that every later stride repeats; each start lies a
uniformly drawn fraction λ of the way from the nominal posture (λ = 0: a flight start) to it.
``reference="feasible"`` replaces the paper's SLIP orbit (k_rel = 10.7, apex 1.05 r0) by the member
of the orbit family at the same speed whose stance force per leg is closest to what the legs'
actuators can give (:func:`symslip.slip.feasible_reference_params`), a deviation from the paper;
its stiffer leg also narrows the bound, whose widths scale with the reference's velocity swings.

Gait levers (deviations from the paper, which prescribes no limb coordination; off by default). The
card's ``alternating_stances`` names two foot sets (Bolt: one leg each; Solo: the diagonal pairs) that
carry alternate SLIP stances: set (k + ℓ) mod 2 carries the stance of cycle k, the leading side
ℓ ∈ {0, 1} drawn at every reset, so the start distribution stays mirror-symmetric. A reflection
maps the feet onto the feet, the sets onto themselves or onto each other (then ℓ flips).
``clock="legs"`` appends each foot's stride phase ψ_f = (φ + 2π·[f carries this cycle's stance]) / 2
as fields ``clock_cos``, ``clock_sin`` with the feet's permutation representation (a stride is two
SLIP cycles; ψ_f ∈ [3π/2, 2π) in the foot's own stance), so an equivariant policy can tell the
legs' roles apart. ``stance_reward=w`` multiplies r_P by 1 − w·(share of the off set's feet on the
ground), the off set being the one not carrying the current cycle's stance: the template's
``n_stance_legs`` legs, alternating. ``stance_bound=True`` makes it part of the bound instead: the
episode ends (violated dimension ``stance_legs``) at a step of the reference's stance where a foot
of the off set is on the ground. ``leg_reward=w`` multiplies r_P by 1 − w + w·k, k ∈ (0, 1] the
carrying set's feet tracking the SLIP's massless leg (:meth:`LocomotionEnv.leg_tracking`): in stance
on the cycle's foot point, in the flight before it held at the touch-down angle at rest length, so
the set that carries the next stance is rewarded for reaching out to land, not only punished for
touching down out of turn; ``leg_clearance=h`` raises that flight target by h·cos(φ/2), so it is
not on the ground right after the other set's lift-off; ``leg_lateral=True`` adds the lateral
offset of the carrying set's mean foot position from the CoM to that kernel's error (the SLIP is
planar: its foot point lies in the CoM's sagittal plane, so a biped's one stance foot lands under
the CoM, not under its hip, and a diagonal pair straddles it). ``swing_reward=w`` multiplies r_P by
1 − w + w·k at the reference's stance steps, k the same kernel for the *off* set's feet on a swing
path (:meth:`LocomotionEnv.swing_tracking`): from the SLIP's lift-off point behind the hip to its
next touch-down point ahead of it, ``leg_clearance`` above the ground, so that the set carrying the
next stance swings forward through this one instead of staying tucked (the flight between two
stances is too short to reach out from a tuck). ``flight_bound=True`` ends the episode (violated dimension
``flight_contact``) where any foot is on the ground in the reference's flight farther than
FLIGHT_BOUND_MARGIN_S from its stances: the template's flight, no tap or shuffle step in it;
``flight_reward=w`` is its soft form, r_P × (1 − w·share of the feet on the ground) at those steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pinocchio as pin

from symslip.envs.simulation import SimConfig, Simulation
from symslip.groups import Field, FieldLayout, Symmetry, analyse_robot, mirror_state
from symslip.robots import Robot, load_robot
from symslip.robots.capacity import leg_capacity
from symslip.slip import DEFAULT_APEX_HEIGHT, SlipParams, feasible_reference_params, make_bound, periodic_gait
from symslip.slip import reference as slip_reference


LEG_REWARD_SCALE = 0.25
"""``leg_reward``: the default length scale σ of its foot-tracking kernel (``leg_scale``), as a fraction of the leg's rest length r0."""


@dataclass(frozen=True)
class LocomotionConfig:
    """Task settings; defaults are the paper's."""

    speed: float = 1.05
    bound: str = "slip"
    epsilon: float | None = None  # None: 0.75 for "slip", 2.0 for "const"
    control_hz: float = 200.0
    substeps: int = 5
    max_episode_steps: int = 1000
    reset_noise: float = 0.02  # uniform joint-position noise [rad] and velocity noise [rad/s] / 10
                               # (start "wide": WIDE_START_NOISE unless set higher)
    k_rel: float = 10.7
    action: str = "torque"
    observation: str = "paper"
    start: str = "apex"
    reference: str = "paper"
    apex_height: float = DEFAULT_APEX_HEIGHT
    clock: str = "none"
    stance_reward: float = 0.0
    stance_bound: bool = False
    leg_reward: float = 0.0
    flight_bound: bool = False
    flight_reward: float = 0.0
    leg_clearance: float = 0.0
    leg_scale: float = LEG_REWARD_SCALE
    swing_reward: float = 0.0
    leg_lateral: bool = False


LEVERS = {"action": ("torque", "pd"), "observation": ("paper", "joint_velocity", "lateral"), "start": ("apex", "flight", "wide", "stance", "stride"),
          "reference": ("paper", "feasible"), "clock": ("none", "legs")}
"""Valid values of the env's learning levers; the first is the paper's."""

WIDE_START_NOISE = 0.5
"""Start "wide": the joint-position noise [rad] (velocities: 10× that in rad/s) of its postures."""
WIDE_START_DRAWS = 100
"""Start "wide": postures drawn until every foot clears the ground, at most this many times."""
WIDE_START_CLEARANCE = 0.005
"""Start "wide": the least foot clearance [m] of a posture (PyBullet reports contacts a little above 0)."""
STANCE_START_SWING = 1.0
"""Start "stance": the joint-position noise [rad] of the legs off the ground (their swing posture)."""
FLIGHT_START_CLEARANCE = 0.01
"""Start "flight": where the nominal posture clears the ground at no flight step (Bolt on the feasible
reference, whose apex is lower), the legs are shortened by IK until the feet are this far [m] above
the ground at the apex (:meth:`LocomotionEnv._retracted_posture`)."""
FLIGHT_BOUND_MARGIN_S = 0.025
"""``flight_bound``: feet may touch down this early before, and lift off this late after, the reference's stance [s]."""


def _check_lever(name: str, value: str) -> str:
    if value not in LEVERS[name]:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(repr, LEVERS[name]))}")
    return value


class LocomotionEnv(gym.Env):
    """A robot card running at a signed target speed inside a SLIP (or constant) space-time bound."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, robot: str | Robot = "bolt", speed: float = 1.05, bound: str = "slip",
                 epsilon: float | None = None, control_hz: float = 200.0, substeps: int = 5,
                 max_episode_steps: int = 1000, reset_noise: float = 0.02, k_rel: float = 10.7,
                 action: str = "torque", observation: str = "paper", start: str = "apex",
                 reference: str = "paper", clock: str = "none", stance_reward: float = 0.0,
                 stance_bound: bool = False, leg_reward: float = 0.0, flight_bound: bool = False,
                 flight_reward: float = 0.0, leg_clearance: float = 0.0, leg_scale: float = LEG_REWARD_SCALE,
                 apex_height: float | None = None, swing_reward: float = 0.0, leg_lateral: bool = False,
                 render_mode: str | None = None, sim: SimConfig | None = None):
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        if not self.robot.feet:
            raise ValueError(f"robot {self.robot.name!r} declares no feet; the locomotion task needs them")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps < 1 or substeps < 1 or control_hz <= 0:
            raise ValueError("max_episode_steps and substeps must be >= 1 and control_hz > 0")
        for name, value in (("action", action), ("observation", observation), ("start", start),
                            ("reference", reference), ("clock", clock)):
            _check_lever(name, value)
        for name, w in (("stance_reward", stance_reward), ("leg_reward", leg_reward), ("flight_reward", flight_reward),
                        ("swing_reward", swing_reward)):
            if not 0.0 <= float(w) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1] (0: off, the paper's), got {w!r}")
        if not 0.0 <= float(leg_clearance) < self.robot.r0:
            raise ValueError(f"leg_clearance must be in [0, r0 = {self.robot.r0}) m (0: the SLIP foot's own "
                             f"height), got {leg_clearance!r}")
        if not (np.isfinite(leg_scale) and leg_scale > 0):
            raise ValueError(f"leg_scale must be a positive fraction of r0, got {leg_scale!r}")
        if leg_lateral and leg_reward == 0:
            raise ValueError("leg_lateral adds a term to leg_reward's kernel: it needs leg_reward > 0")
        if leg_clearance > 0 and leg_reward == 0:
            raise ValueError("leg_clearance shapes leg_reward's flight target: it needs leg_reward > 0")
        if swing_reward > 0 and leg_clearance <= 0:
            raise ValueError("swing_reward's path runs leg_clearance above the ground: it needs leg_clearance > 0 "
                             "(on the ground it would reward the off set for touching down in the stance)")
        if apex_height is not None and reference == "feasible":
            raise ValueError("apex_height is chosen by reference 'feasible'; give one or the other")
        if apex_height is not None and not (np.isfinite(apex_height) and apex_height > 0):
            raise ValueError(f"apex_height must be a positive number (units of r0), got {apex_height!r}")
        apex_height = DEFAULT_APEX_HEIGHT if apex_height is None else float(apex_height)
        if reference == "feasible":  # the SLIP orbit the robot's legs can best push (replaces k_rel)
            k_rel, apex_height = feasible_reference_params(self.robot.mass, self.robot.r0, self.robot.n_stance_legs,
                                                           float(speed), leg_capacity(self.robot))
        if action == "pd" and self.robot.pd is None:
            raise ValueError(f"action 'pd' needs PD gains: robot card {self.robot.card_path or self.robot.name} "
                             f"has no field 'pd' (pd: {{kp, kd, action_scale}})")
        self.config = LocomotionConfig(float(speed), bound, epsilon, float(control_hz), int(substeps),
                                       int(max_episode_steps), float(reset_noise), float(k_rel),
                                       action, observation, start, reference, float(apex_height), clock,
                                       float(stance_reward), bool(stance_bound), float(leg_reward), bool(flight_bound),
                                       float(flight_reward), float(leg_clearance), float(leg_scale),
                                       float(swing_reward), bool(leg_lateral))
        self.render_mode = render_mode
        self.dt = 1.0 / control_hz
        params = SlipParams(mass=self.robot.mass, r0=self.robot.r0, n_stance_legs=self.robot.n_stance_legs,
                            k_rel=k_rel)
        # One reference per (robot, speed, dt): cached by symslip.slip, so resets never recompute it.
        # Episodes start at the apex of cycle 0, so the horizon covers one cycle more than an episode.
        period = periodic_gait(params, self.config.speed, apex_height=apex_height).period
        horizon = (max_episode_steps + int(np.ceil(period / self.dt)) + 1) * self.dt
        self.reference = slip_reference(params, self.config.speed, self.dt, horizon_s=horizon, apex_height=apex_height)
        self.bound = make_bound(bound, self.reference, epsilon)
        rs = analyse_robot(self.robot)
        self.symmetry = rs.symmetry()
        extra = {"paper": [], "joint_velocity": [Field("qdot", rs.parts.joints)],
                 "lateral": [Field("qdot", rs.parts.joints), Field("y_error", rs.parts.lateral)]}[observation]
        self._stance_set, self._set_swap = None, None  # foot -> set index; per element: does it swap the sets
        if clock != "none" or stance_reward > 0 or stance_bound or leg_reward > 0 or swing_reward > 0 or start in ("stance", "stride"):
            self._stance_set, self._set_swap = self._alternating_stances(rs)
        if clock == "legs":
            extra += [Field("clock_cos", rs.parts.feet), Field("clock_sin", rs.parts.feet)]
        if extra:
            layout = self.symmetry.obs_layout
            layout = FieldLayout(layout.group, [*layout.fields, *extra], layout.name)
            self.symmetry = Symmetry(rs.group, layout, self.symmetry.action_layout, rs.rejected)
        self._group = rs.group
        self._lead = 0
        self._stance_bound = bool(stance_bound)  # switched by set_stance_bound (a curriculum)
        self._flight_bound = bool(flight_bound)  # switched by set_flight_bound (a curriculum)
        margin = int(round(FLIGHT_BOUND_MARGIN_S * control_hz))  # flight steps this close to a stance are free
        near = np.convolve(self.reference.in_stance.astype(float), np.ones(2 * margin + 1), mode="same") > 0
        self._airborne = ~near  # flight_bound: no foot may be on the ground here
        self.layout = self.symmetry.obs_layout
        self.sim = Simulation(rs, sim or SimConfig(physics_dt=self.dt / substeps))
        self.model = self.sim.model
        self._mass = float(pin.computeTotalMass(self.model))
        if abs(self.sim.config.physics_dt * substeps - self.dt) > 1e-12:
            raise ValueError("sim.physics_dt * substeps must equal 1 / control_hz")
        n = self.robot.n_joints
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float32)
        lim = self.robot.limits
        self._tau_max = lim.torque
        self._power_norm = float(np.linalg.norm(lim.torque * lim.velocity))
        self._tau_norm = float(np.linalg.norm(lim.torque))
        self._data = self.model.createData()
        self._step = 0
        cycle_steps = max(1, int(round(period / self.dt)))
        self._apex_step = int(np.argmax(self.reference.state[:cycle_steps, 2]))  # apex of cycle 0
        self._start_step = self._apex_step
        self._feet = [self.model.getFrameId(f) for f in self.robot.feet]
        chains = [self._leg_chain(f) for f in self._feet]
        self._leg_dofs = [np.array([self.model.joints[j].idx_v for j in c]) for c in chains]
        self._leg_tops = [c[0] for c in chains]
        self._flight_posture = None  # start "flight": the nominal posture, unless it clears the ground nowhere
        if start == "apex":
            self._start_steps = np.array([self._apex_step])
        elif start == "stance":
            self._start_steps = self._stance_starts()
        else:
            self._start_steps = self._flight_starts(cycle_steps)
            if start == "flight" and len(self._start_steps) == 0:
                self._flight_posture = self._retracted_posture(FLIGHT_START_CLEARANCE)
                self._start_steps = self._flight_starts(cycle_steps, self._flight_posture)
            if len(self._start_steps) == 0:
                self._start_steps = np.array([self._apex_step])
        if start == "stride":
            if self.robot.stride_posture is None:
                raise ValueError(f"start 'stride' needs the robot card field stride_posture (joint angles of a "
                                 f"mid-flight stride); {self.robot.card_path or self.robot.name} has none")
            swap = int(np.flatnonzero(self._set_swap)[0])  # an element that swaps the sets: the other side's posture
            self._stride_postures = (self.robot.stride_posture, self._mirrored_joints(swap, self.robot.stride_posture))
            self._start_steps = np.intersect1d(self._start_steps, self._flight_starts(cycle_steps, self.robot.stride_posture))
        self._qd_scale = 1.0 / lim.velocity
        if leg_reward > 0:
            self._slip_legs = self._slip_leg_vectors()
        if swing_reward > 0:
            self._swing_legs = self._swing_leg_vectors()

    def _alternating_stances(self, rs) -> tuple[np.ndarray, np.ndarray]:
        """The card's two alternating foot sets as a set index per foot, and per group element whether
        it swaps the sets (ValueError when the card names none or an element splits a set)."""
        robot = self.robot
        if robot.alternating_stances is None:
            raise ValueError(f"the gait levers (clock, stance_reward, stance_bound, start 'stance' or 'stride') need the robot card field "
                             f"alternating_stances "
                             f"(two lists of n_stance_legs feet); {robot.card_path or robot.name} has none")
        member = np.array([0 if f in robot.alternating_stances[0] else 1 if f in robot.alternating_stances[1]
                           else -1 for f in robot.feet])
        if (member < 0).any():
            raise ValueError(f"alternating_stances of {robot.name} leave feet "
                             f"{[f for f, m in zip(robot.feet, member) if m < 0]} out")
        swaps = []
        for k, name in enumerate(rs.group.names):
            perm = rs.group.feet_map(k, len(robot.feet))
            mapped = np.empty_like(member)
            mapped[perm] = member  # the set that foot perm[i] takes over from foot i
            if np.array_equal(mapped, member) or np.array_equal(mapped, 1 - member):
                swaps.append(not np.array_equal(mapped, member))
            else:
                raise ValueError(f"reflection {name!r} does not map the alternating stances "
                                 f"{robot.alternating_stances} of {robot.name} onto themselves")
        return member, np.array(swaps)

    def carrying(self, step: int) -> np.ndarray:
        """1.0 for each foot of the set that carries the stance of ``step``'s SLIP cycle."""
        return (((self.reference.cycle[step] + self._lead) % 2) == self._stance_set).astype(float)

    def _flight_starts(self, cycle_steps: int, posture: np.ndarray | None = None) -> np.ndarray:
        """Flight steps of cycle 0 (φ < π) where the nominal posture (or ``posture``: then by
        WIDE_START_CLEARANCE) with the CoM on the reference keeps every foot above the ground (none:
        an empty array)."""
        q = self.robot.neutral_q()
        if posture is not None:
            q[7:] = posture
        margin = 0.0 if posture is None else WIDE_START_CLEARANCE
        steps = [k for k in range(cycle_steps) if self.reference.phase[k] < np.pi
                 and self.sim.foot_clearance(self._posed(q, self.reference.state[k])) > margin]
        return np.array(steps, dtype=int)

    def _retracted_posture(self, clearance: float) -> np.ndarray:
        """The nominal posture with every leg shortened (IK) until its foot is ``clearance`` above the
        ground with the CoM at the reference's apex, each foot kept at its nominal distance ahead of
        its hip; averaged over the group, so it stays mirror-symmetric (ValueError if IK fails)."""
        model, data = self.model, self._data
        s_S = self.reference.state[self._apex_step]
        q = self._posed(self.robot.neutral_q(), s_S)
        pin.framesForwardKinematics(model, data, q)
        ahead = np.array([[data.oMf[f].translation[0] - data.oMi[h].translation[0], 0.0, 0.0]
                          for f, h in zip(self._feet, self._leg_tops)])
        q, err = self._stance_pose(q, s_S, ahead, np.ones(len(self._feet), dtype=bool), height=clearance)
        if err > 1e-4:
            raise ValueError(f"start 'flight': no posture of {self.robot.name} puts its feet {clearance} m above the "
                             f"ground at the reference's apex (IK error {err:.3g} m)")
        n = len(self._group.names)
        return sum((self._mirrored_joints(k, q[7:]) / n for k in range(n)), np.zeros(self.robot.n_joints))

    def _mirrored_joints(self, k: int, x: np.ndarray) -> np.ndarray:
        """Group element k's image of a joint vector ``x`` (its signed permutation of the joints)."""
        perm, sign = self._group.joint_map(k, self.robot.n_joints)
        image = np.empty(self.robot.n_joints)
        image[perm] = sign * x
        return image

    def _stance_starts(self) -> np.ndarray:
        """Where start "stance" begins: the steps of cycle 0's compression where the SLIP leg pushes
        with 5–50 % of its peak force. (Later, deeper in the stance, the CoM on the reference leaves a
        leg too compressed to push what the reference asks: no policy could recover.)"""
        ref = self.reference
        force = np.linalg.norm(ref.grf, axis=1) * ((ref.cycle == 0) & ref.in_stance)
        peak = int(np.argmax(force))
        steps = np.flatnonzero((force > 0.05 * force[peak]) & (force < 0.5 * force[peak]))
        steps = steps[steps < peak]
        if len(steps) == 0:
            raise ValueError("start 'stance': the reference's first cycle has no stance step with a leg force")
        return steps

    def _leg_chain(self, frame: int) -> list[int]:
        """The joints between the base and a foot frame, from the hip down."""
        return [j for j in self.model.supports[self.model.frames[frame].parent] if self.model.joints[j].idx_v >= 6]

    def _slip_leg_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """The SLIP's massless leg at every reference step: foot minus CoM along x, and the foot's
        height above the ground. In stance it ends on the cycle's foot point; in flight it is held at
        the touch-down angle at rest length, its foot raised by leg_clearance·cos(φ/2) (φ ∈ [0, π)
        the flight's phase: the full clearance at the other leg's lift-off, none at touch-down)."""
        ref, gait = self.reference, self.reference.gait
        r0, theta = ref.params.r0, gait.touchdown_angle
        st = ref.in_stance
        dx = np.full(ref.n_steps, r0 * np.sin(theta))
        height = np.maximum(0.0, ref.state[:, 2] - r0 * np.cos(theta))
        height += self.config.leg_clearance * np.cos(ref.phase / 2) * ~st
        dx[st] = ref.cycle[st] * gait.stride_length + gait.foot_x - ref.state[st, 0]
        height[st] = 0.0
        return dx, height

    def _swing_leg_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """``swing_reward``'s path at every reference step: foot minus hip along x, −r0·sin θ·cos(π·s)
        (θ the touch-down angle, s ∈ [0, 1) the stance's progress: from the SLIP's lift-off point
        behind the hip to its touch-down point ahead), and the foot's height, leg_clearance (where
        leg_reward's flight target starts). Flight steps carry no path (NaN)."""
        ref, gait = self.reference, self.reference.gait
        st = ref.in_stance
        progress = (ref.phase - np.pi) / np.pi
        dx = np.where(st, -ref.params.r0 * np.sin(gait.touchdown_angle) * np.cos(np.pi * progress), np.nan)
        return dx, np.where(st, self.config.leg_clearance, np.nan)

    def _tracking(self, q: np.ndarray, feet: np.ndarray, dx: float, height: float, lateral: bool = False) -> float:
        """The mean over ``feet`` of exp(−‖e‖² / σ²), σ = leg_scale · r0, e = foot − target in the
        sagittal plane: x the hip's plus ``dx``, z ``height`` plus the foot's radius; ``lateral``: e
        also has y, the feet's mean y minus the CoM's (the same for every foot of the set)."""
        model, data = self.model, self._data
        pin.framesForwardKinematics(model, data, q)
        height += self.sim.config.foot_radius
        sigma = self.config.leg_scale * self.reference.params.r0
        e_y = 0.0
        if lateral:
            com_y = float(pin.centerOfMass(model, data, q)[1])
            e_y = sum(float(data.oMf[self._feet[f]].translation[1]) for f in feet) / len(feet) - com_y
        k = []
        for f in feet:
            foot = data.oMf[self._feet[f]].translation
            hip = data.oMi[self._leg_tops[f]].translation
            e = np.array([foot[0] - hip[0] - dx, foot[2] - height, e_y])
            k.append(float(np.exp(-float(e @ e) / sigma**2)))
        return sum(k) / len(k)  # the mean in np.mean's order (a plain sum below 8 terms)

    def leg_tracking(self, q: np.ndarray, step: int) -> float:
        """``leg_reward``'s kernel (:meth:`_tracking`) for the feet of the set carrying ``step``'s SLIP
        cycle, on the SLIP leg: x the SLIP leg's, z the SLIP foot's height above the ground (0 in
        stance; in flight the reference CoM's height plus the leg's, plus the clearance). (The height
        is the SLIP foot's own, not the leg's from the robot's CoM: a CoM below the reference's would
        put that target on the ground mid-flight and reward a tap.) With ``leg_lateral``, also the
        set's mean foot y against the CoM's."""
        dx, height = self._slip_legs[0][step], self._slip_legs[1][step]
        return self._tracking(q, np.flatnonzero(self.carrying(step)), dx, height, self.config.leg_lateral)

    def swing_tracking(self, q: np.ndarray, step: int) -> float:
        """``swing_reward``'s kernel (:meth:`_tracking`) at a stance step of the reference for the feet
        of the off set (those that carry the next stance) on the swing path (:meth:`_swing_leg_vectors`)."""
        if not self.reference.in_stance[step]:
            raise ValueError(f"swing_tracking: reference step {step} is in flight, where the swing path has no target")
        dx, height = self._swing_legs[0][step], self._swing_legs[1][step]
        return self._tracking(q, np.flatnonzero(1.0 - self.carrying(step)), dx, height)

    def _slip_foot(self, step: int) -> np.ndarray:
        """SLIP foot point minus CoM at a stance step, in the sagittal plane: along −F at the leg's
        length r = r0 − |F| / k."""
        fx, fz = self.reference.grf[step]
        force = float(np.hypot(fx, fz))
        r = self.reference.params.r0 - force / self.reference.params.k
        return -r / force * np.array([fx, 0.0, fz])

    def _stance_pose(self, q: np.ndarray, s_S: np.ndarray, offset: np.ndarray, stance: np.ndarray,
                     iterations: int = 40, height: float = 0.0) -> tuple[np.ndarray, float]:
        """``q`` with the CoM at s_S[:3] and each ``stance`` foot on the ground (or ``height`` above
        it), its hip's forward position plus the SLIP leg vector ``offset`` ahead (one per foot, or one
        for all; its lateral position kept; damped least squares on the stance legs' joints); returns
        it and the largest foot position error [m]."""
        model, data = self.model, self._data
        r = self.sim.config.foot_radius + height
        offset = np.broadcast_to(offset, (len(self._feet), 3))
        err = np.inf
        for _ in range(iterations):
            q = self._posed(q, s_S)
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            err, dq = 0.0, np.zeros(model.nv)
            for f in np.flatnonzero(stance):
                frame, dofs = self._feet[f], self._leg_dofs[f]
                hip = data.oMi[self._leg_tops[f]].translation  # the leg's first joint
                foot = data.oMf[frame].translation
                e = np.array([hip[0] + offset[f][0], foot[1], r]) - foot  # sagittal: legs without abduction reach it
                err = max(err, float(np.linalg.norm(e)))
                J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3, dofs]
                dq[dofs] = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), e)
            if err < 1e-5:
                break
            q = pin.integrate(model, q, dq)
        return self._posed(q, s_S), err

    def _stance_velocity(self, q: np.ndarray, v: np.ndarray, s_S: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """``v`` with the base's linear velocity and the stance legs' joint velocities such that the
        CoM moves at s_S[3:] and the stance feet stand still (no base rotation)."""
        model, data = self.model, self._data
        v = v.copy()
        v[3:6] = 0.0
        pin.computeJointJacobians(model, data, q)
        jac = {f: pin.getFrameJacobian(model, data, self._feet[f], pin.LOCAL_WORLD_ALIGNED)[:3]
               for f in np.flatnonzero(stance)}
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        for _ in range(10):
            pin.computeCentroidalMomentum(model, data, q, v)
            v[:3] += R.T @ (s_S[3:] - data.hg.linear / self._mass)
            for f, J in jac.items():
                dofs = self._leg_dofs[f]
                rest = J @ v - J[:, dofs] @ v[dofs]
                v[dofs] = np.linalg.lstsq(J[:, dofs], -rest, rcond=None)[0]
        return v

    def _posed(self, q: np.ndarray, s_S: np.ndarray) -> np.ndarray:
        """``q`` with the base translated so that the CoM sits at s_S[:3]."""
        pin.centerOfMass(self.model, self._data, q)
        q = q.copy()
        q[:3] += s_S[:3] - self._data.com[0]
        return q

    def set_epsilon(self, epsilon: float) -> None:
        """Rescale the bound (e.g. a curriculum); takes effect at the next check."""
        self.bound = self.bound.with_epsilon(epsilon)

    def set_stance_bound(self, on: bool) -> None:
        """Switch the stance bound (its curriculum); takes effect at the next step."""
        if on and self._stance_set is None:
            raise ValueError("set_stance_bound(True) needs an env built with a gait lever (e.g. stance_bound=True)")
        self._stance_bound = bool(on)

    def set_flight_bound(self, on: bool) -> None:
        """Switch the flight bound (its curriculum); takes effect at the next step."""
        self._flight_bound = bool(on)

    # ------------------------------------------------------------------ state and observation
    def _centroidal(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CoM state s_G = [x, y, z, ẋ, ẏ, ż] (world), base-frame momentum h_G and R_B."""
        model, data = self.model, self._data
        pin.computeCentroidalMomentum(model, data, q, v)  # also computes data.com[0], data.hg
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        h = data.hg
        s_G = np.concatenate([data.com[0], h.linear / self._mass])
        return s_G, np.concatenate([R.T @ h.linear, R.T @ h.angular]), R

    def _observe(self, q: np.ndarray, v: np.ndarray, contacts: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        s_G, h_B, R = self._centroidal(q, v)
        phi = self.reference.phase[step]
        parts = [h_B, s_G[2:3], R[:, :2].T.ravel(), q[7:], [np.cos(phi), np.sin(phi)],
                 [self.config.speed - s_G[3]], contacts]
        if self.config.observation != "paper":
            parts.append(v[6:] * self._qd_scale)
        if self.config.observation == "lateral":
            parts.append([s_G[1] - self.reference.state[step][1]])
        if self.config.clock == "legs":
            psi = 0.5 * (phi + 2.0 * np.pi * self.carrying(step))
            parts += [np.cos(psi), np.sin(psi)]
        obs = np.concatenate(parts)
        return obs.astype(np.float32), s_G

    # ------------------------------------------------------------------ gymnasium API
    def initial_state(self, rng: np.random.Generator, s_S: np.ndarray | None = None, R: np.ndarray | None = None,
                      lead: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Nominal posture (+ seeded joint noise) with the CoM at ``s_S`` (default: the reference's
        state at the start step; ``R``: the reflection that maps the reference's state to ``s_S``).

        Start "wide": noise of at least WIDE_START_NOISE, the posture redrawn until every foot clears
        the ground (the test is mirror-invariant, so the start distribution stays symmetric).
        Start "stance": see :meth:`_stance_state` (``lead``: the leading side, default the env's)."""
        robot, model = self.robot, self.model
        s_S = self.reference.state[self._start_step] if s_S is None else s_S
        if self.config.start == "stance":
            return self._stance_state(rng, s_S, np.eye(3) if R is None else R, self._lead if lead is None else lead)
        wide = self.config.start == "wide"
        noise = max(self.config.reset_noise, WIDE_START_NOISE) if wide else self.config.reset_noise
        for _ in range(WIDE_START_DRAWS if wide else 1):
            q = robot.neutral_q()
            if self._flight_posture is not None:
                q[7:] = self._flight_posture
            if self.config.start == "stride":  # the leading side's, from nominal (λ = 0) to the card's (λ = 1)
                q[7:] += rng.uniform() * (self._stride_postures[self._lead if lead is None else lead] - q[7:])
            q[7:] += rng.uniform(-noise, noise, robot.n_joints)
            v = np.zeros(model.nv)
            v[6:] = rng.uniform(-noise, noise, robot.n_joints) * 10.0
            q = self._posed(q, s_S)
            if not wide or self.sim.foot_clearance(q) > WIDE_START_CLEARANCE:
                break
        else:
            raise RuntimeError(f"start 'wide': no posture of {WIDE_START_DRAWS} draws clears the ground "
                               f"at reference step {self._start_step}")
        # Base velocity such that the CoM velocity equals the reference's (joint motion included).
        pin.computeCentroidalMomentum(model, self._data, q, v)
        v[:3] += s_S[3:] - self._data.hg.linear / self._mass
        return q, v

    def _stance_state(self, rng: np.random.Generator, s_S: np.ndarray, R: np.ndarray, lead: int):
        """A mid-stride start: the CoM on the reference at a stance step, the feet of the set that
        carries it (leading side ``lead``) on the ground where the SLIP leg puts its foot (relative
        to each foot's hip) and standing still; the other legs in a random swing posture (joint
        noise STANCE_START_SWING, redrawn until they clear the ground)."""
        robot, model, data = self.robot, self.model, self._data
        stance = ((self.reference.cycle[self._start_step] + lead) % 2) == self._stance_set
        swing = np.zeros(robot.n_joints, dtype=bool)
        for f in np.flatnonzero(~stance):
            swing[self._leg_dofs[f] - 6] = True
        offset = R @ self._slip_foot(self._start_step)
        noise = self.config.reset_noise
        for _ in range(WIDE_START_DRAWS):
            q = robot.neutral_q()
            q[7:] += np.where(swing, rng.uniform(-STANCE_START_SWING, STANCE_START_SWING, robot.n_joints), 0.0)
            v = np.zeros(model.nv)
            v[6:] = np.where(swing, rng.uniform(-noise, noise, robot.n_joints) * 10.0, 0.0)
            q, err = self._stance_pose(q, s_S, offset, stance)
            pin.framesForwardKinematics(model, data, q)
            clear = min(data.oMf[self._feet[f]].translation[2] for f in np.flatnonzero(~stance))
            if err < 1e-3 and clear - self.sim.config.foot_radius > WIDE_START_CLEARANCE:
                return q, self._stance_velocity(q, v, s_S, stance)
        raise RuntimeError(f"start 'stance': no posture of {WIDE_START_DRAWS} draws puts the stance feet on the "
                           f"ground and the others clear of it at reference step {self._start_step}")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start at the reference apex. ``options={"mirror": g}`` starts in the exact mirror image of
        the start that ``reset(seed=seed)`` gives in the env whose speed is this one's mirrored
        (for the transversal reflection: the env at −speed)."""
        super().reset(seed=seed)
        g = (options or {}).get("mirror")
        if len(self._start_steps) > 1:
            self._start_step = int(self._start_steps[self.np_random.integers(len(self._start_steps))])
        lead = 0
        if self._stance_set is not None:  # the leading side, mirrored with the start
            lead = self._lead = int(self.np_random.integers(2))
            if g is not None and self._set_swap[self._group.index(g)]:
                self._lead = 1 - self._lead
        if g is None:
            q, v = self.initial_state(self.np_random)
        else:
            k = self._group.index(g)
            R = self._group.base_matrix(k)
            R6 = np.kron(np.eye(2), R)
            q, v = self.initial_state(self.np_random, R6 @ self.reference.state[self._start_step], R, lead)
            q, v = mirror_state(self.model, R, *self._group.joint_map(k, self.robot.n_joints), q, v)
        self.sim.set_state(q, v)
        self._step = self._start_step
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
        if self.config.action == "pd":
            pd = self.robot.pd
            target = self.robot.nominal_posture + pd.action_scale * a
            tau = self.sim.step_pd(target, pd.kp, pd.kd, self._tau_max, self.config.substeps)
        else:
            tau = a * self._tau_max
            self.sim.step(tau, self.config.substeps)
        self._step += 1
        q, v = self.sim.get_state()
        contacts, forces = self.sim.foot_contacts()
        obs, s_G = self._observe(q, v, contacts, self._step)
        check = self.bound.check(s_G, self._step)
        qd = v[6:]
        r_P = max(0.0, 1.0 - np.linalg.norm(tau * qd) / self._power_norm) * max(0.0, 1.0 - np.linalg.norm(tau) / self._tau_norm)
        inside, violated = check.inside, check.violated
        carrying = None if self._stance_set is None else self.carrying(self._step)
        if carrying is not None:
            off_down = float((1.0 - carrying) @ contacts)  # the off set's feet on the ground
            if self.config.stance_reward > 0:
                r_P *= 1.0 - self.config.stance_reward * off_down / float((1.0 - carrying).sum())
            if self.config.leg_reward > 0:
                r_P *= 1.0 - self.config.leg_reward * (1.0 - self.leg_tracking(q, self._step))
            if self.config.swing_reward > 0 and self.reference.in_stance[self._step]:
                r_P *= 1.0 - self.config.swing_reward * (1.0 - self.swing_tracking(q, self._step))
            if self._stance_bound and self.reference.in_stance[self._step] and off_down > 0:
                inside, violated = False, (*violated, "stance_legs")
        if self.config.flight_reward > 0 and self._airborne[self._step]:
            r_P *= 1.0 - self.config.flight_reward * float(contacts.mean())
        if self._flight_bound and self._airborne[self._step] and contacts.any():
            inside, violated = False, (*violated, "flight_contact")
        reward = float(r_P) if inside else 0.0
        terminated = not inside
        truncated = (self._step - self._start_step) >= self.config.max_episode_steps
        info = {"com_state": s_G, "reference_state": self.reference.state[self._step].copy(),
                "reference_in_stance": self.reference.in_stance_at(self._step), "violated": violated,
                "reference_grf": self.reference.grf[self._step].copy(), "contacts": contacts, "foot_force_z": forces,
                "torque": tau, "joint_velocity": qd, "power": float(np.sum(np.abs(tau * qd)))}
        if carrying is not None:
            info["carrying"] = carrying
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        q, _ = self.sim.get_state()
        target = np.array([q[0], q[1], max(q[2] - 0.1, 0.1)])
        return self.sim.render(target)

    def close(self):
        self.sim.close()
