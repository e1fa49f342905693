# Solo-12: 12-DoF quadruped (abduction + hip flexion + knee per leg).
name: solo12
urdf: solo_description/robots/solo12.urdf
feet: [FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT]
r0: 0.24
n_stance_legs: 2
alternating_stances: [[FL_FOOT, HR_FOOT], [FR_FOOT, HL_FOOT]]   # a trot: diagonal pairs alternating
limits:
  position: 3.141592653589793
  velocity: 12.566370614359172
  torque: 2.7
nominal_posture:
  FL_HAA: 0.0
  FL_HFE: 0.6
  FL_KFE: -1.2
  FR_HAA: 0.0
  FR_HFE: 0.6
  FR_KFE: -1.2
  HL_HAA: 0.0
  HL_HFE: -0.6
  HL_KFE: 1.2
  HR_HAA: 0.0
  HR_HFE: -0.6
  HR_KFE: 1.2
speeds: [0.60, 0.96]
