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
  upper: {k_t: 6.6085981676355995e-06, k_q: 2.467673232451205e-07, i_r: 0.0002175349599724889,
    k_q0: 0.029441241932416776, k_q1: 0.001411219045785451, speed_min: 150.0, speed_max: 1100.0}
  lower: {k_t: 1.00939297653757e-05, k_q: 1.5617928498097399e-07, i_r: 0.00021725958878251856,
    k_q0: 0.014603107887453635, k_q1: 0.003334678534348587, speed_min: 150.0, speed_max: 1100.0}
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
identification:
  tool: wrenchid 0.1.0
  created: '2026-12-21T23:28:12+00:00'
  modes: [stand]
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
    propulsion.upper.k_t:
      value: 6.6085982e-06
      unit: N/(rad/s)²
      std_error: 1.375e-09
      ci95: [6.6055818e-06, 6.6116145e-06]
      fit: stand.speed_accel
      std_error_naive: 8.726e-10
      prior: 6.6045992e-06
    propulsion.upper.k_q:
      value: 2.4676732e-07
      unit: N·m/(rad/s)²
      std_error: 1.51e-09
      ci95: [2.4360682e-07, 2.4992783e-07]
      fit: stand.speed_accel
      std_error_naive: 1.51e-09
      prior: 2.4664061e-07
    propulsion.upper.i_r:
      value: 0.00021753496
      unit: kg·m²
      std_error: 5.374e-07
      ci95: [0.0002162776, 0.00021879232]
      fit: stand.speed_accel
      std_error_naive: 5.374e-07
      prior: 0.00021748
    propulsion.lower.k_t:
      value: 1.009393e-05
      unit: N/(rad/s)²
      std_error: 1.528e-09
      ci95: [1.0090807e-05, 1.0097052e-05]
      fit: stand.speed_accel
      std_error_naive: 8.66e-10
      prior: 1.0096821e-05
    propulsion.lower.k_q:
      value: 1.5617928e-07
      unit: N·m/(rad/s)²
      std_error: 1.485e-09
      ci95: [1.5310449e-07, 1.5925408e-07]
      fit: stand.speed_accel
      std_error_naive: 1.485e-09
      prior: 1.5614372e-07
    propulsion.lower.i_r:
      value: 0.00021725959
      unit: kg·m²
      std_error: 5.728e-07
      ci95: [0.00021583887, 0.0002186803]
      fit: stand.speed_accel
      std_error_naive: 5.728e-07
      prior: 0.00021748
    propulsion.upper.k_q0:
      value: 0.029441242
      unit: N·m/A
      std_error: 3.302e-05
      ci95: [0.029371194, 0.02951129]
      fit: stand.current
      std_error_naive: 1.876e-05
      prior: 0.029404
    propulsion.upper.k_q1:
      value: 0.001411219
      unit: N·m/A²
      std_error: 2.085e-06
      ci95: [0.00140683, 0.0014156081]
      fit: stand.current
      std_error_naive: 1.022e-06
      prior: 0.0014099
    propulsion.lower.k_q0:
      value: 0.014603108
      unit: N·m/A
      std_error: 3.785e-05
      ci95: [0.014523334, 0.014682882]
      fit: stand.current
      std_error_naive: 1.882e-05
      prior: 0.014545
    propulsion.lower.k_q1:
      value: 0.0033346785
      unit: N·m/A²
      std_error: 3.907e-06
      ci95: [0.0033260454, 0.0033433117]
      fit: stand.current
      std_error_naive: 1.554e-06
      prior: 0.003336
    propulsion.upper.c_t:
      value: 0.051167963
      unit: '1'
      std_error: 1.064e-05
      ci95: [0.051144609, 0.051191317]
      fit: stand.speed_accel
      std_error_naive: 6.757e-06
      prior: 0.051137
      derived_from: propulsion.upper.k_t
      applied: false
    propulsion.upper.c_q:
      value: 0.0075221626
      unit: '1'
      std_error: 4.603e-05
      ci95: [0.0074258216, 0.0076185036]
      fit: stand.speed_accel
      std_error_naive: 4.603e-05
      prior: 0.0075183
      derived_from: propulsion.upper.k_q
      applied: false
    propulsion.lower.c_t:
      value: 0.078153613
      unit: '1'
      std_error: 1.183e-05
      ci95: [0.078129436, 0.07817779]
      fit: stand.speed_accel
      std_error_naive: 6.705e-06
      prior: 0.078176
      derived_from: propulsion.lower.k_t
      applied: false
    propulsion.lower.c_q:
      value: 0.0047607842
      unit: '1'
      std_error: 4.525e-05
      ci95: [0.0046670557, 0.0048545127]
      fit: stand.speed_accel
      std_error_naive: 4.525e-05
      prior: 0.0047597
      derived_from: propulsion.lower.k_q
      applied: false
  fits:
    stand.speed_accel:
      model: −w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] +
        I_r,g Σ ω̇_i [0; δ_i n_i] − bias(t)   (eqs. 5-7)
      parameters: [propulsion.upper.k_t, propulsion.upper.k_q, propulsion.upper.i_r,
        propulsion.lower.k_t, propulsion.lower.k_q, propulsion.lower.i_r]
      fit:
        samples: 689
        rows: 2756
        r2: {fz: 0.999989, mx: 0.999994, my: 0.999993, mz: 0.995369}
        rms_residual: {fz: 0.0155098, mx: 0.00251443, my: 0.0029316, mz: 0.0135815}
        r2_mean: 0.998836
        condition_number: 9.90376
      holdout:
        samples: 295
        rows: 1180
        r2: {fz: 0.999995, mx: 0.999973, my: 0.999979, mz: 0.993104}
        rms_residual: {fz: 0.0159807, mx: 0.00277317, my: 0.00239124, mz: 0.0130832}
        r2_mean: 0.998263
        condition_number: 36.937
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 50
        dof: 49
        dof_effective: {propulsion.upper.k_t: 11.3, propulsion.upper.k_q: 19.0, propulsion.upper.i_r: 7.39,
          propulsion.lower.k_t: 29.5, propulsion.lower.k_q: 22.5, propulsion.lower.i_r: 5.69}
        block_samples: 19.7
        correlation_samples: 3.98
        se_inflation_vs_naive: {propulsion.upper.k_t: 1.58, propulsion.upper.k_q: 1.0,
          propulsion.upper.i_r: 1.0, propulsion.lower.k_t: 1.76, propulsion.lower.k_q: 1.0,
          propulsion.lower.i_r: 1.0, 'tare[0].fx@0.909s': 1.77, 'tare[0].fx@15.062s': 1.82,
          'tare[0].fy@0.909s': 1.62, 'tare[0].fy@15.062s': 2.08, 'tare[0].fz@0.909s': 1.79,
          'tare[0].fz@15.062s': 1.45, 'tare[0].mx@0.909s': 1.4, 'tare[0].mx@15.062s': 1.43,
          'tare[0].my@0.909s': 1.59, 'tare[0].my@15.062s': 1.49, 'tare[0].mz@0.909s': 1.0,
          'tare[0].mz@15.062s': 1.0}
        channel_sigma: {fx: 0.01186, fy: 0.01138, fz: 0.01443, mx: 0.002208, my: 0.002555,
          mz: 0.0119}
        outlier_rows: 0
        cutoff_hz: 15.0
        decimation: 6
        speeds: measured
        tare: bias knots at the start and end of every motors-off segment, fitted
          jointly and interpolated linearly
        errors_in_variables: bias-compensated for the measured-speed/current noise
        speed_delay_s: 0.001909
        delays: estimated
        tare_parameters: 12
    stand.speed:
      model: −w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] −
        bias(t)
      parameters: [propulsion.upper.k_t, propulsion.upper.k_q, propulsion.lower.k_t,
        propulsion.lower.k_q]
      fit:
        samples: 689
        rows: 2756
        r2: {fz: 0.999989, mx: 0.999994, my: 0.999993, mz: 0.14489}
        rms_residual: {fz: 0.0155098, mx: 0.00251443, my: 0.0029316, mz: 0.184553}
        r2_mean: 0.786217
        condition_number: 9.84091
      holdout:
        samples: 295
        rows: 1180
        r2: {fz: 0.999995, mx: 0.999973, my: 0.999979, mz: 0.279801}
        rms_residual: {fz: 0.0159807, mx: 0.00277317, my: 0.00239124, mz: 0.133705}
        r2_mean: 0.819937
        condition_number: 35.6796
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 18
        dof: 17
        dof_effective: {propulsion.upper.k_t: 7.37, propulsion.upper.k_q: 8.12, propulsion.lower.k_t: 17.0,
          propulsion.lower.k_q: 8.19}
        block_samples: 54.7
        correlation_samples: 13.66
        se_inflation_vs_naive: {propulsion.upper.k_t: 1.21, propulsion.upper.k_q: 2.16,
          propulsion.lower.k_t: 1.72, propulsion.lower.k_q: 1.8, 'tare[0].fx@0.909s': 1.77,
          'tare[0].fx@15.062s': 1.48, 'tare[0].fy@0.909s': 1.69, 'tare[0].fy@15.062s': 2.19,
          'tare[0].fz@0.909s': 1.56, 'tare[0].fz@15.062s': 1.52, 'tare[0].mx@0.909s': 1.33,
          'tare[0].mx@15.062s': 1.27, 'tare[0].my@0.909s': 1.46, 'tare[0].my@15.062s': 1.28,
          'tare[0].mz@0.909s': 1.55, 'tare[0].mz@15.062s': 2.01}
        channel_sigma: {fx: 0.01186, fy: 0.01138, fz: 0.01443, mx: 0.002208, my: 0.002555,
          mz: 0.1545}
        outlier_rows: 0
        cutoff_hz: 15.0
        decimation: 6
        speeds: measured
        tare: bias knots at the start and end of every motors-off segment, fitted
          jointly and interpolated linearly
        errors_in_variables: bias-compensated for the measured-speed/current noise
        speed_delay_s: 0.001909
        delays: estimated
        tare_parameters: 12
    stand.current:
      model: −w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + Σ_g Σ_i (K_q0,g + K_q1,g |i_i|)
        i_i [0; δ_i n_i] − bias(t)   (eq. 8, odd in i for braking)
      parameters: [propulsion.upper.k_q0, propulsion.upper.k_q1, propulsion.lower.k_q0,
        propulsion.lower.k_q1]
      fit:
        samples: 689
        rows: 2756
        r2: {fz: 0.999989, mx: 0.999994, my: 0.999993, mz: 0.999969}
        rms_residual: {fz: 0.0155098, mx: 0.00251443, my: 0.0029316, mz: 0.00111984}
        r2_mean: 0.999986
        condition_number: 16.8953
      holdout:
        samples: 295
        rows: 1180
        r2: {fz: 0.999995, mx: 0.999973, my: 0.999979, mz: 0.999947}
        rms_residual: {fz: 0.0159807, mx: 0.00277317, my: 0.00239124, mz: 0.00114273}
        r2_mean: 0.999974
        condition_number: 20.0946
      method:
        estimator: weighted least squares
        standard_errors: batch means over contiguous time blocks (sandwich), Student
          t with each parameter's effective degrees of freedom
        blocks: 50
        dof: 49
        dof_effective: {propulsion.upper.k_t: 11.3, propulsion.upper.k_q0: 15.9, propulsion.upper.k_q1: 17.5,
          propulsion.lower.k_t: 29.5, propulsion.lower.k_q0: 17.3, propulsion.lower.k_q1: 10.7}
        block_samples: 19.7
        correlation_samples: 4.72
        se_inflation_vs_naive: {propulsion.upper.k_t: 1.58, propulsion.upper.k_q0: 1.76,
          propulsion.upper.k_q1: 2.04, propulsion.lower.k_t: 1.76, propulsion.lower.k_q0: 2.01,
          propulsion.lower.k_q1: 2.51, 'tare[0].fx@0.909s': 1.77, 'tare[0].fx@15.062s': 1.82,
          'tare[0].fy@0.909s': 1.62, 'tare[0].fy@15.062s': 2.08, 'tare[0].fz@0.909s': 1.79,
          'tare[0].fz@15.062s': 1.45, 'tare[0].mx@0.909s': 1.4, 'tare[0].mx@15.062s': 1.43,
          'tare[0].my@0.909s': 1.59, 'tare[0].my@15.062s': 1.49, 'tare[0].mz@0.909s': 1.39,
          'tare[0].mz@15.062s': 1.41}
        channel_sigma: {fx: 0.01186, fy: 0.01138, fz: 0.01443, mx: 0.002208, my: 0.002555,
          mz: 0.00101}
        outlier_rows: 0
        cutoff_hz: 15.0
        decimation: 6
        speeds: measured
        tare: bias knots at the start and end of every motors-off segment, fitted
          jointly and interpolated linearly
        errors_in_variables: bias-compensated for the measured-speed/current noise
        speed_delay_s: 0.001909
        current_delay_s: 0.001974
        delays: estimated
        tare_parameters: 12
  data:
  - path: datasets/stand/log.mcap
    sha256: e708ef73983e574f1292d354b1102b471cd053c2c5c6a90c7ad4640d38b2ec1f
    format: mcap
    mode: stand
    duration_s: 15.998
    fit_ranges_s:
    - [2.076, 10.332]
    holdout_ranges_s:
    - [10.344, 13.872]
    samples_fit: 689
    samples_holdout: 295
    excluded: {invalid: 1, glitch: 0, motors_off: 318}
  warnings: []
