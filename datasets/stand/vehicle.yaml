name: coaxial-hexacopter
mass: 2.445
inertia: [0.0306, 0.0316, 0.045]
cog: [0.000439, -0.000118, 0.000642]
air_density: 1.225
rotors:
- position: [0.1375, 0.238157, -0.05]
  axis: [0.0, 0.0, -1.0]
  spin: 1
  diameter: 0.254
  group: upper
- position: [-0.275, 0.0, -0.05]
  axis: [0.0, 0.0, -1.0]
  spin: 1
  diameter: 0.254
  group: upper
- position: [0.1375, -0.238157, -0.05]
  axis: [0.0, 0.0, -1.0]
  spin: 1
  diameter: 0.254
  group: upper
- position: [0.1375, 0.238157, 0.05]
  axis: [0.0, 0.0, -1.0]
  spin: -1
  diameter: 0.254
  group: lower
- position: [-0.275, 0.0, 0.05]
  axis: [0.0, 0.0, -1.0]
  spin: -1
  diameter: 0.254
  group: lower
- position: [0.1375, -0.238157, 0.05]
  axis: [0.0, 0.0, -1.0]
  spin: -1
  diameter: 0.254
  group: lower
propulsion:
  upper: {k_t: 6.604599154572856e-06, k_q: 2.466406102675475e-07, i_r: 0.00021748,
    k_q0: 0.029404, k_q1: 0.0014099, speed_min: 150.0, speed_max: 1100.0}
  lower: {k_t: 1.0096821157046512e-05, k_q: 1.5614371768756846e-07, i_r: 0.00021748,
    k_q0: 0.014545, k_q1: 0.003336, speed_min: 150.0, speed_max: 1100.0}
motor_time_constant: 0.03
pole_pairs: 7
hull:
  box: [0.8, 0.74, 0.2]
ft_sensor:
  position: [0.0, 0.0, 0.1]
  rpy_deg: [180.0, -0.0, -30.0]
  frame: FRD
  measures: on_vehicle
topics: {rotor_current: '/motor_current:current'}
