# Bolt: 6-DoF biped (ODRI). Values from the paper's robot table.
name: bolt
urdf: bolt_description/robots/bolt.urdf
feet: [FL_FOOT, FR_FOOT]
r0: 0.35                      # hip height [m]
n_stance_legs: 1              # legs touching the ground together in SLIP stance
alternating_stances: [[FL_FOOT], [FR_FOOT]]   # a run: one leg per SLIP stance, legs alternating
limits:
  position: 3.141592653589793 # |q| [rad]
  velocity: 12.566370614359172 # |qdot| [rad/s] (4 pi)
  torque: 2.7                 # |tau| [N m]
pd:                           # joint PD targets (action "pd"): q* = posture + action_scale * a
  kp: 6.0                     # [N m / rad]
  kd: 0.2                     # [N m s / rad]
  action_scale: 1.0           # [rad] target offset at |a| = 1
nominal_posture:              # joint angles [rad], URDF order; feet clear the ground at the SLIP apex
  FL_HAA: 0.0
  FL_HFE: 0.5
  FL_KFE: -1.0
  FR_HAA: 0.0
  FR_HFE: 0.5
  FR_KFE: -1.0
stride_posture:               # start "stride": FL tucked forward to land, FR trailing after its push-off
  FL_HFE: -0.4                # (the foot 0.25 m ahead of the hip, 0.08 m below it)
  FL_KFE: -1.75
  FR_HFE: 0.8                 # (the foot 0.10 m behind the hip, 0.34 m below it)
  FR_KFE: -1.0
speeds: [1.05, 2.10]          # target forward speeds [m/s]
