name: coaxial-hexacopter
mass: 2.445
inertia: [0.030626161655946334, 0.03158315583170019, 0.04500231859781697]
cog: [0.0004436769958945455, -0.00012160516039620219, 0.0007218650717776447]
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
  created: '2026-12-13T16:53:57+00:00'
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
      value: 0.030626162
      unit: kg·m²
      std_error: 4.573e-05
      ci95: [0.030529815, 0.030722508]
      fit: flight.inertia
      std_error_naive: 2.31e-05
      prior: 0.0306
    inertia.yy:
      value: 0.031583156
      unit: kg·m²
      std_error: 3.351e-05
      ci95: [0.031513412, 0.0316529]
      fit: flight.inertia
      std_error_naive: 2.107e-05
      prior: 0.0316
    inertia.zz:
      value: 0.045002319
      unit: kg·m²
      std_error: 0.0001854
      ci95: [0.044608701, 0.045395936]
      fit: flight.inertia
      std_error_naive: 0.000135
      prior: 0.045
    cog.x:
      value: 0.000443677
      unit: m
      std_error: 1.397e-05
      ci95: [0.00041461843, 0.00047273556]
      fit: flight.inertia
      std_error_naive: 6.969e-06
      prior: 0.000439
    cog.y:
      value: -0.00012160516
      unit: m
      std_error: 1.178e-05
      ci95: [-0.00014611189, -9.7098435e-05]
      fit: flight.inertia
      std_error_naive: 6.726e-06
      prior: -0.000118
    cog.z:
      value: 0.00072186507
      unit: m
      std_error: 5.729e-05
      ci95: [0.00060112494, 0.00084260521]
      fit: flight.inertia
      std_error_naive: 3.004e-05
      prior: 0.000642
  fits:
    flight.inertia:
      model: 𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r
        ω̇) n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)
      parameters: [inertia.xx, inertia.yy, inertia.zz, cog.x, cog.y, cog.z]
      fit:
        samples: 403
        rows: 1209
        r2: {mx: 0.999794, my: 0.999837, mz: 0.9911}
        rms_residual: {mx: 0.00313501, my: 0.00324909, mz: 0.0101044}
        r2_mean: 0.99691
        condition_number: 1.57991
      holdout:
        samples: 172
        rows: 516
        r2: {mx: 0.999904, my: 0.999538, mz: 0.992157}
        rms_residual: {mx: 0.00343912, my: 0.00287911, mz: 0.0102278}
        r2_mean: 0.997199
        condition_number: 1.60898
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 22
        dof: 21
        dof_effective: {inertia.xx: 17.3, inertia.yy: 20.7, inertia.zz: 15.7, cog.x: 21.0,
          cog.y: 21.0, cog.z: 17.3}
        block_samples: 18.3
        correlation_samples: 4.51
        se_inflation_vs_naive: {inertia.xx: 1.98, inertia.yy: 1.59, inertia.zz: 1.37,
          cog.x: 2.01, cog.y: 1.75, cog.z: 1.91}
        channel_sigma: {mx: 0.003135, my: 0.003249, mz: 0.0101}
        outlier_rows: 0
        cutoff_hz: 10.0
        inertia: diagonal
        cog_torque: gravity
        propagated: []
        errors_in_variables: bias-compensated for the gyro noise in ω̇
        speed_delay_s: [0.005122]
        delays: [estimated]
        tilt_rms_deg: 15.4
  data:
  - path: datasets/excitation/log.mcap
    sha256: 2afa0fcfc0500d2a754796b3febcfa5c3dfcb1f7cfb9d391e8eeacd52146c4b5
    format: mcap
    mode: flight
    duration_s: 11.998
    fit_ranges_s:
    - [0.26, 8.3]
    holdout_ranges_s:
    - [8.32, 11.74]
    samples_fit: 403
    samples_holdout: 172
    excluded: {invalid: 1, glitch: 0, ground_or_idle: 0, saturated: 0}
  warnings: []
