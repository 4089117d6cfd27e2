# Bitcraze Crazyflie 2.1 Brushless, with the model published alongside the nanodrone-sysid-benchmark
# flights (Busetto et al.): m = 0.045 kg, J, arm 0.0353 m in an X layout, k_T and k_Q.
# Rotors in the benchmark's m1..m4 order: front right, back right, back left, front left.
# Spin: m1 and m3 turn counter-clockwise seen from above (drag torque clockwise, spin -1), m2 and
# m4 clockwise; the flights confirm it (with the opposite signs flight identification finds a
# negative I_zz). The ESCs report electrical RPM of 6-pole-pair motors. No propeller diameter is
# published, so no C_T/C_Q; the hull is the frame's outline.
name: crazyflie-2.1-brushless
mass: 0.045
inertia: [2.3951e-5, 2.3951e-5, 3.2347e-6]
cog: [0.0, 0.0, 0.0]
air_density: 1.225
rotors:
  - {position: [0.0353, 0.0353, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [-0.0353, 0.0353, 0.0], axis: [0, 0, -1], spin: 1, group: main}
  - {position: [-0.0353, -0.0353, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [0.0353, -0.0353, 0.0], axis: [0, 0, -1], spin: 1, group: main}
propulsion:
  main: {k_t: 3.72e-8, k_q: 7.74e-12}
pole_pairs: 6
hull: {box: [0.10, 0.10, 0.03]}
