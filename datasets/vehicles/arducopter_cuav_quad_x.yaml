# An ArduCopter QUAD/X (FRAME_CLASS 1, FRAME_TYPE 1), for replaying DataFlash logs that carry
# motor PWM only (RCOU, no ESC telemetry), such as a CUAVv5Nano quad on a 3S battery whose
# size nobody published. From ArduPilot's frame definition: motors in RCOU order C1..C4 =
# motor 1 front right and 2 rear left (counter-clockwise seen from above, spin -1), 3 front
# left and 4 rear right (clockwise, spin +1). The PWM range, MOT_SPIN_MIN/MAX and MOT_THST_EXPO
# come from the log's PARM records.
# Rotor axes: the frame's -z seen from the IMU, R_trim^T [0, 0, -1] with the log's board trim
# AHRS_TRIM_X 0.013805 rad, AHRS_TRIM_Y 0.010554 rad (the autopilot's own measure of how the
# board sits in the frame; the IMU and the attitude are in the board's axes): a rotor axis
# specific to that vehicle. For another ArduCopter QUAD/X use its trim or [0, 0, -1].
# ASSUMED (replace by measured values for absolute numbers): mass 1.4 kg, arm 0.225 m (a
# 450-size frame: rotors at +-0.159 m), inertia diag(0.015, 0.015, 0.027) kg m^2,
# torque_ratio 0.015 m (k_Q/k_T of a 10-inch propeller), motor_time_constant 0.05 s, hull
# 0.6 x 0.6 x 0.2 m.
# What does not depend on them (docs/identify.md, "Command-only flights"): the thrust curve e,
# thrust_max per kilogram, the implied hover throttle, the relative rotor effectiveness eta (up
# to the small dynamic torques), the force bias as a fraction of the weight.
name: arducopter-cuav-quad-x
mass: 1.4
inertia: [0.015, 0.015, 0.027]
cog: [0.0, 0.0, 0.0]
rotors:
  - {position: [0.159, 0.159, 0.0], axis: [0.010554, -0.013804, -0.999849], spin: -1, group: main}
  - {position: [-0.159, -0.159, 0.0], axis: [0.010554, -0.013804, -0.999849], spin: -1, group: main}
  - {position: [0.159, -0.159, 0.0], axis: [0.010554, -0.013804, -0.999849], spin: 1, group: main}
  - {position: [-0.159, 0.159, 0.0], axis: [0.010554, -0.013804, -0.999849], spin: 1, group: main}
propulsion:
  main: {torque_ratio: 0.015}
motor_time_constant: 0.05
hull: {box: [0.6, 0.6, 0.2]}
