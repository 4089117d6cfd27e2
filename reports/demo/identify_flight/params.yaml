name: coaxial-hexacopter
mass: 2.445
inertia: [0.03065173270829, 0.03160774312883325, 0.04501927170157823]
cog: [0.00044399936863267765, -0.00012152787490803955, 0.0007374637127302874]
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
  upper: {k_t: 6.6085981676355995e-06, k_q: 2.467673232451205e-07, i_r: 0.0002175349599724889,
    k_q0: 0.029404, k_q1: 0.0014099, speed_min: 150.0, speed_max: 1100.0}
  lower: {k_t: 1.00939297653757e-05, k_q: 1.5617928498097399e-07, i_r: 0.00021725958878251856,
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
topics: {velocity: '/mocap/twist:twist.linear', rotor_current: '/motor_current:current'}
identification:
  tool: wrenchid 0.1.0
  created: '2026-12-21T23:28:12+00:00'
  modes: [flight]
  options: {holdout: 0.3, loss: linear, cutoff_hz: null, rotor_inertia: auto, tare: auto,
    inertia: diagonal, hover: auto, cog: true, cog_torque: gravity}
  standard_errors: standard errors from the residuals through the sandwich (XᵀWX)⁻¹
    Ω (XᵀWX)⁻¹, with Ω the batch-means estimate over contiguous time blocks at least
    four integrated autocorrelation times long (autocorrelated residuals), never below
    the textbook σ²(XᵀWX)⁻¹; 95 % intervals from Student's t with each parameter's
    effective degrees of freedom (Satterthwaite over the blocks' contributions, at
    most blocks − 1); regressors built from noisy measurements are bias-compensated
    (errors in variables)
  parameters:
    inertia.xx:
      value: 0.030651733
      unit: kg·m²
      std_error: 4.431e-05
      ci95: [0.030559309, 0.030744156]
      fit: flight.inertia
      std_error_naive: 2.317e-05
      prior: 0.0306
    inertia.yy:
      value: 0.031607743
      unit: kg·m²
      std_error: 3.357e-05
      ci95: [0.031534944, 0.031680542]
      fit: flight.inertia
      std_error_naive: 2.108e-05
      prior: 0.0316
    inertia.zz:
      value: 0.045019272
      unit: kg·m²
      std_error: 0.000152
      ci95: [0.044702193, 0.04533635]
      fit: flight.inertia
      std_error_naive: 0.0001353
      prior: 0.045
    cog.x:
      value: 0.00044399937
      unit: m
      std_error: 1.401e-05
      ci95: [0.00041478393, 0.00047321481]
      fit: flight.inertia
      std_error_naive: 6.97e-06
      prior: 0.000439
    cog.y:
      value: -0.00012152787
      unit: m
      std_error: 1.116e-05
      ci95: [-0.00014481056, -9.8245187e-05]
      fit: flight.inertia
      std_error_naive: 6.747e-06
      prior: -0.000118
    cog.z:
      value: 0.00073746371
      unit: m
      std_error: 6.113e-05
      ci95: [0.0006097973, 0.00086513013]
      fit: flight.inertia
      std_error_naive: 3.013e-05
      prior: 0.000642
    drag.x:
      value: -0.024584758
      unit: N·s/m
      std_error: 0.04802
      ci95: [-0.12393246, 0.074762941]
      fit: flight.drag
      std_error_naive: 0.03572
      applied: false
      note: 'not determined by these logs (negative: not a drag); the prior is kept'
    drag.y:
      value: 0.0078769408
      unit: N·s/m
      std_error: 0.003922
      ci95: [-0.00034127138, 0.016095153]
      fit: flight.drag
      std_error_naive: 0.002479
      applied: false
      note: not determined by these logs (standard error 50% of the value, interval
        contains 0); the prior is kept
    drag.z:
      value: 0.018360139
      unit: N·s/m
      std_error: 0.009546
      ci95: [-0.0012791904, 0.037999469]
      fit: flight.drag
      std_error_naive: 0.006141
      applied: false
      note: not determined by these logs (standard error 52% of the value, interval
        contains 0); the prior is kept
    rotor_drag:
      value: 5.5255365e-08
      unit: N·s/m per rad/s
      std_error: 6.932e-07
      ci95: [-1.3960969e-06, 1.5066076e-06]
      fit: flight.drag
      std_error_naive: 5.023e-07
      applied: false
      note: not determined by these logs (standard error 1255% of the value, interval
        contains 0); the prior is kept
  fits:
    flight.inertia:
      model: 𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r
        ω̇) n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)
      parameters: [inertia.xx, inertia.yy, inertia.zz, cog.x, cog.y, cog.z]
      fit:
        samples: 402
        rows: 1206
        r2: {mx: 0.999793, my: 0.999837, mz: 0.991115}
        rms_residual: {mx: 0.00314093, my: 0.00324561, mz: 0.0101078}
        r2_mean: 0.996915
        condition_number: 1.5795
      holdout:
        samples: 173
        rows: 519
        r2: {mx: 0.999907, my: 0.999545, mz: 0.99219}
        rms_residual: {mx: 0.00337217, my: 0.00288778, mz: 0.0101792}
        r2_mean: 0.997214
        condition_number: 1.61128
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 21
        dof: 20
        dof_effective: {inertia.xx: 20.0, inertia.yy: 12.5, inertia.zz: 20.0, cog.x: 20.0,
          cog.y: 20.0, cog.z: 19.6}
        block_samples: 19.1
        correlation_samples: 4.58
        se_inflation_vs_naive: {inertia.xx: 1.91, inertia.yy: 1.59, inertia.zz: 1.12,
          cog.x: 2.01, cog.y: 1.65, cog.z: 2.03}
        channel_sigma: {mx: 0.003141, my: 0.003246, mz: 0.01011}
        outlier_rows: 0
        cutoff_hz: 10.0
        inertia: diagonal
        cog_torque: gravity
        propagated: []
        errors_in_variables: bias-compensated for the gyro noise in ω̇
        speed_delay_s: [0.005122]
        delays: [estimated]
        tilt_rms_deg: 15.41
  data:
  - path: datasets/excitation/log.mcap
    sha256: 2afa0fcfc0500d2a754796b3febcfa5c3dfcb1f7cfb9d391e8eeacd52146c4b5
    format: mcap
    mode: flight
    duration_s: 11.998
    fit_ranges_s:
    - [0.26, 8.28]
    holdout_ranges_s:
    - [8.3, 11.74]
    samples_fit: 402
    samples_holdout: 173
    excluded: {invalid: 1, glitch: 0, ground_or_idle: 0, saturated: 0}
  warnings: ['flight: no drag coefficient is determined by these logs']
