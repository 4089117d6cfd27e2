# Bitcraze Crazyflie 2.1 with its stock brushed motors and propellers, for the Bitcraze system-id
# deck exports (the whole vehicle on a one-axis load cell: weight[g], pwm, rpm1..rpm4).
# Rotors in the firmware's M1..M4 order (the deck's rpm1..rpm4): front right, back right, back
# left, front left in the X layout; M1 and M3 turn counter-clockwise seen from above (spin -1),
# M2 and M4 clockwise.
# From Bitcraze's specification: take-off mass 27 g, motor-to-motor diagonal 92 mm (rotors at
# +-0.0325 m).
# ASSUMED (not measured here; replace for absolute numbers): the inertia, diag(1.395e-5,
# 1.436e-5, 2.173e-5) kg m^2, the published identification of the Crazyflie 2.0 (Forster 2015),
# whose frame the 2.1 shares; the hull, the frame's outline. No propeller diameter is given, so
# no C_T; k_t, thrust_max and thrust_expo are left out: `wrenchid identify` fits them from the
# deck (docs/identify.md, "rotor-stand").
name: crazyflie-2.1
mass: 0.027
inertia: [1.395e-5, 1.436e-5, 2.173e-5]
cog: [0.0, 0.0, 0.0]
air_density: 1.225
rotors:
  - {position: [0.0325, 0.0325, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [-0.0325, 0.0325, 0.0], axis: [0, 0, -1], spin: 1, group: main}
  - {position: [-0.0325, -0.0325, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [0.0325, -0.0325, 0.0], axis: [0, 0, -1], spin: 1, group: main}
propulsion:
  main: {}
hull: {box: [0.10, 0.10, 0.03]}
