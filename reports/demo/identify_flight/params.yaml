name: coaxial-hexacopter
mass: 2.445
inertia: [0.03035906967753286, 0.03151942400144659, 0.04480926032501211]
cog: [0.00044847069219901937, -0.00012462988553206243, 0.0006027363177626751]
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
  created: '2026-12-13T16:20:53+00:00'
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
      value: 0.03035907
      unit: kg·m²
      std_error: 0.0002041
      ci95: [0.029942688, 0.030775452]
      fit: flight.inertia
      std_error_naive: 0.0001517
      prior: 0.0306
    inertia.yy:
      value: 0.031519424
      unit: kg·m²
      std_error: 0.0001994
      ci95: [0.031103176, 0.031935672]
      fit: flight.inertia
      std_error_naive: 0.0001531
      prior: 0.0316
    inertia.zz:
      value: 0.04480926
      unit: kg·m²
      std_error: 0.000277
      ci95: [0.044247699, 0.045370822]
      fit: flight.inertia
      std_error_naive: 0.000277
      prior: 0.045
    cog.x:
      value: 0.00044847069
      unit: m
      std_error: 7.942e-05
      ci95: [0.0002873226, 0.00060961878]
      fit: flight.inertia
      std_error_naive: 4.925e-05
      prior: 0.000439
    cog.y:
      value: -0.00012462989
      unit: m
      std_error: 7.283e-05
      ci95: [-0.00027097924, 2.1719472e-05]
      fit: flight.inertia
      std_error_naive: 4.276e-05
      prior: -0.000118
    cog.z:
      value: 0.00060273632
      unit: m
      std_error: 0.0005107
      ci95: [-0.0004328309, 0.0016383035]
      fit: flight.inertia
      std_error_naive: 0.0002096
      prior: 0.000642
  fits:
    flight.inertia:
      model: 𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r
        ω̇) n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)
      parameters: [inertia.xx, inertia.yy, inertia.zz, cog.x, cog.y, cog.z]
      fit:
        samples: 405
        rows: 1215
        r2: {mx: 0.990954, my: 0.99099, mz: 0.983946}
        rms_residual: {mx: 0.0207044, my: 0.0240724, mz: 0.0135394}
        r2_mean: 0.98863
        condition_number: 1.58262
      holdout:
        samples: 174
        rows: 522
        r2: {mx: 0.991094, my: 0.989868, mz: 0.987689}
        rms_residual: {mx: 0.0328987, my: 0.0136176, mz: 0.0130203}
        r2_mean: 0.98955
        condition_number: 1.61319
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 50
        dof: 49
        dof_effective: {inertia.xx: 31.0, inertia.yy: 19.8, inertia.zz: 36.3, cog.x: 35.5,
          cog.y: 49.0, cog.z: 36.2}
        block_samples: 8.1
        correlation_samples: 1.39
        se_inflation_vs_naive: {inertia.xx: 1.35, inertia.yy: 1.3, inertia.zz: 1.0,
          cog.x: 1.61, cog.y: 1.7, cog.z: 2.44}
        channel_sigma: {mx: 0.0207, my: 0.02407, mz: 0.01354}
        outlier_rows: 0
        cutoff_hz: 10.0
        inertia: diagonal
        cog_torque: gravity
        propagated: []
        errors_in_variables: bias-compensated for the gyro noise in ω̇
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
