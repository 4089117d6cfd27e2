name: coaxial-hexacopter
mass: 2.445
inertia: [0.030626508370936827, 0.031582967080877745, 0.04500153836408745]
cog: [0.00044470370346757425, -0.00012030625255509845, 0.0007217637388063067]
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
  created: '2026-12-13T16:29:33+00:00'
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
      value: 0.030626508
      unit: kg·m²
      std_error: 4.672e-05
      ci95: [0.030528953, 0.030724064]
      fit: flight.inertia
      std_error_naive: 2.305e-05
      prior: 0.0306
    inertia.yy:
      value: 0.031582967
      unit: kg·m²
      std_error: 3.542e-05
      ci95: [0.031508686, 0.031657248]
      fit: flight.inertia
      std_error_naive: 2.093e-05
      prior: 0.0316
    inertia.zz:
      value: 0.045001538
      unit: kg·m²
      std_error: 0.0001755
      ci95: [0.044626481, 0.045376595]
      fit: flight.inertia
      std_error_naive: 0.0001346
      prior: 0.045
    cog.x:
      value: 0.0004447037
      unit: m
      std_error: 1.34e-05
      ci95: [0.00041684656, 0.00047256084]
      fit: flight.inertia
      std_error_naive: 6.903e-06
      prior: 0.000439
    cog.y:
      value: -0.00012030625
      unit: m
      std_error: 1.156e-05
      ci95: [-0.00014434308, -9.6269429e-05]
      fit: flight.inertia
      std_error_naive: 6.696e-06
      prior: -0.000118
    cog.z:
      value: 0.00072176374
      unit: m
      std_error: 5.491e-05
      ci95: [0.00060630227, 0.0008372252]
      fit: flight.inertia
      std_error_naive: 2.991e-05
      prior: 0.000642
  fits:
    flight.inertia:
      model: 𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r
        ω̇) n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)
      parameters: [inertia.xx, inertia.yy, inertia.zz, cog.x, cog.y, cog.z]
      fit:
        samples: 405
        rows: 1215
        r2: {mx: 0.999793, my: 0.999838, mz: 0.991073}
        rms_residual: {mx: 0.00312906, my: 0.00322688, mz: 0.0100947}
        r2_mean: 0.996902
        condition_number: 1.57976
      holdout:
        samples: 174
        rows: 522
        r2: {mx: 0.999913, my: 0.999543, mz: 0.99227}
        rms_residual: {mx: 0.00325457, my: 0.00288744, mz: 0.01034}
        r2_mean: 0.997242
        condition_number: 1.61319
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 22
        dof: 21
        dof_effective: {inertia.xx: 19.7, inertia.yy: 18.4, inertia.zz: 14.5, cog.x: 21.0,
          cog.y: 21.0, cog.z: 17.8}
        block_samples: 18.4
        correlation_samples: 4.47
        se_inflation_vs_naive: {inertia.xx: 2.03, inertia.yy: 1.69, inertia.zz: 1.3,
          cog.x: 1.94, cog.y: 1.73, cog.z: 1.84}
        channel_sigma: {mx: 0.003129, my: 0.003227, mz: 0.01009}
        outlier_rows: 0
        cutoff_hz: 10.0
        inertia: diagonal
        cog_torque: gravity
        propagated: []
        errors_in_variables: bias-compensated for the gyro noise in ω̇
        speed_delay_s: 0.005042
        delays: estimated
        tilt_rms_deg: 15.37
  data:
  - path: datasets/excitation/log.mcap
    sha256: 2afa0fcfc0500d2a754796b3febcfa5c3dfcb1f7cfb9d391e8eeacd52146c4b5
    format: mcap
    mode: flight
    duration_s: 11.998
    fit_ranges_s:
    - [0.22, 8.3]
    holdout_ranges_s:
    - [8.32, 11.78]
    samples_fit: 405
    samples_holdout: 174
    excluded: {invalid: 1, glitch: 0, ground_or_idle: 0, saturated: 0}
  warnings: []
