name: coaxial-hexacopter
mass: 2.445
inertia: [0.03038345649769113, 0.03153379000090439, 0.0448190048166361]
cog: [0.000451615330012345, -0.00012368387529738552, 0.0006176243556003829]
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
  created: '2026-12-13T14:56:05+00:00'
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
      value: 0.030383456
      unit: kg·m²
      std_error: 0.0001811
      ci95: [0.03000957, 0.030757343]
      fit: flight.inertia
      std_error_naive: 0.0001349
      prior: 0.0306
    inertia.yy:
      value: 0.03153379
      unit: kg·m²
      std_error: 0.0001373
      ci95: [0.031253599, 0.031813981]
      fit: flight.inertia
      std_error_naive: 0.0001373
      prior: 0.0316
    inertia.zz:
      value: 0.044819005
      unit: kg·m²
      std_error: 0.000239
      ci95: [0.044319107, 0.045318903]
      fit: flight.inertia
      std_error_naive: 0.000239
      prior: 0.045
    cog.x:
      value: 0.00045161533
      unit: m
      std_error: 5.823e-05
      ci95: [0.00033244092, 0.00057078974]
      fit: flight.inertia
      std_error_naive: 3.979e-05
      prior: 0.000439
    cog.y:
      value: -0.00012368388
      unit: m
      std_error: 7.478e-05
      ci95: [-0.00027398049, 2.6612738e-05]
      fit: flight.inertia
      std_error_naive: 4.356e-05
      prior: -0.000118
    cog.z:
      value: 0.00061762436
      unit: m
      std_error: 0.0004182
      ci95: [-0.00023617975, 0.0014714285]
      fit: flight.inertia
      std_error_naive: 0.0001832
      prior: 0.000642
  fits:
    flight.inertia:
      model: 𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r
        ω̇) n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)
      parameters: [inertia.xx, inertia.yy, inertia.zz, cog.x, cog.y, cog.z]
      fit:
        samples: 510
        rows: 1530
        r2: {mx: 0.991079, my: 0.990932, mz: 0.984972}
        rms_residual: {mx: 0.0237507, my: 0.0220396, mz: 0.0130846}
        r2_mean: 0.988994
        condition_number: 1.58505
      holdout:
        samples: 219
        rows: 657
        r2: {mx: 0.9909, my: 0.991172, mz: 0.984592}
        rms_residual: {mx: 0.0286591, my: 0.0222848, mz: 0.0150093}
        r2_mean: 0.988888
        condition_number: 1.64979
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 50
        dof: 49
        dof_effective: {inertia.xx: 23.9, inertia.yy: 30.4, inertia.zz: 19.2, cog.x: 28.5,
          cog.y: 48.7, cog.z: 30.3}
        block_samples: 10.2
        correlation_samples: 1.01
        se_inflation_vs_naive: {inertia.xx: 1.34, inertia.yy: 1.0, inertia.zz: 1.0,
          cog.x: 1.46, cog.y: 1.72, cog.z: 2.28}
        channel_sigma: {mx: 0.02375, my: 0.02204, mz: 0.01308}
        outlier_rows: 0
        cutoff_hz: 10.0
        inertia: diagonal
        cog_torque: gravity
        propagated: []
        errors_in_variables: bias-compensated for the gyro noise in ω̇
        tilt_rms_deg: 15.85
  data:
  - path: datasets/excitation/log.mcap
    sha256: 6b442ca1c291bc077472d61b9b207f363b69ee5e962bdac66db801684c86cf34
    format: mcap
    mode: flight
    duration_s: 14.998
    fit_ranges_s:
    - [0.22, 10.4]
    holdout_ranges_s:
    - [10.42, 14.78]
    samples_fit: 510
    samples_holdout: 219
    excluded: {invalid: 1, glitch: 0, ground_or_idle: 0, saturated: 0}
  warnings: []
