# A PX4 quadrotor in the generic X layout (airframe 4001), for replaying PX4 logs that carry
# motor commands only (PWM ESCs: actuator_motors, no esc_status), such as an FMU-v6C quad whose
# size nobody published. What the log's parameters say is used as is:
#   rotor order, positions and senses: CA_ROTOR0..3 (front right, rear left, front left, rear
#     right; CA_ROTORn_KM > 0 is counter-clockwise seen from above, spin -1 here);
#   torque_ratio: |CA_ROTORn_KM| = 0.05 m, the moment coefficient PX4's allocation uses.
# Everything else is ASSUMED and must be replaced by measured values for absolute numbers:
#   mass 5.0 kg, arm 0.35 m (rotors at +-0.2475 m), inertia diag(0.12, 0.12, 0.22) kg m^2,
#   motor_time_constant 0.04 s, hull 0.9 x 0.9 x 0.25 m.
# What does not depend on them (docs/identify.md, "Command-only flights"): the thrust curve e,
# thrust_max per kilogram of mass, the implied hover command, and the relative rotor
# effectiveness eta (up to the small dynamic torques I w' / (m L)); the force bias as a fraction
# of the weight. thrust_max is left out: `wrenchid identify --mode flight` fits it.
name: px4-generic-quad-x
mass: 5.0
inertia: [0.12, 0.12, 0.22]
cog: [0.0, 0.0, 0.0]
rotors:
  - {position: [0.2475, 0.2475, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [-0.2475, -0.2475, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [0.2475, -0.2475, 0.0], axis: [0, 0, -1], spin: 1, group: main}
  - {position: [-0.2475, 0.2475, 0.0], axis: [0, 0, -1], spin: 1, group: main}
propulsion:
  main: {torque_ratio: 0.05}
motor_time_constant: 0.04
hull: {box: [0.9, 0.9, 0.25]}
