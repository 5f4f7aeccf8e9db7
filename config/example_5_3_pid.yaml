# PID baseline for Example 5.3: example_5_3.yaml with only the controller replaced (same plant,
# friction, command, duration). Written by bench/tune_pid.py --write.
# Rule: triple closed-loop pole at -p for the nominal plant M s^2 + C s + K (friction is the
# disturbance the integral rejects): K_d = 3 p M - C, K_p = 3 p^2 M - K, K_i = p^3 M, K_ff = K.
# Sweep, 100 s runs: p in {2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150} rad/s, T_f in {1, 2, 5,
# 10} ms. Criterion: least RMS z / A (last period) with the 1 % band reached, peak |u| <= 563.0 N
# and peak |u| after 1 s <= 179.4 N (the RCAC run's), nominal phase margin >= 45 deg; ties within
# 1 %: the larger margin.
# Chosen: p = 100 rad/s, T_f = 1 ms: RMS z / A 1.416e-07, t 1 % 0.000 s, peak |u| 464.3 N, peak
# |u| after 1 s 5.82 N, RMS u 4.110 N, phase margin 45.4 deg.
/**:
  ros__parameters:
    scenario:
      name: example_5_3_pid
      description: PID baseline for Example 5.3 with Maxwell-slip friction (Fig. 6)
      duration_s: 100.0  # not printed in the paper: five command periods
    plant:
      masses_kg: [1.0]  # M
      spring_stiffness_n_per_m: 1.0  # K
      damping_n_s_per_m: 1.0  # C
      sample_period_s: 0.001  # h
      discretisation: zoh  # paper: forward Euler, Eqs. (12)-(17); 'euler' is available
    friction:
      mass_1:
        model: maxwell_slip  # N = 4 elements
        element_stiffness_n_per_m: [1.0, 0.3, 0.1, 0.4]  # lambda_i
        element_deadband_m: [0.5, 1.0, 0.5, 0.5]  # Delta_i
    command:
      kind: harmonic  # r = 5 sin(pi/10 t)
      amplitudes_m: [5.0]
      frequencies_rad_s: [0.3141592653589793]  # pi/10
      phases_rad: [0.0]
    controller:
      type: pid  # triple pole at -p, p = 100 rad/s
      proportional_gain_n_per_m: 29999.0  # K_p = 3 p^2 M - K
      integral_gain_n_per_m_s: 1000000.0  # K_i = p^3 M
      derivative_gain_n_s_per_m: 299.0  # K_d = 3 p M - C
      derivative_filter_time_s: 0.001  # T_f
      derivative_source: error  # rate of e = r - y
      feedforward_gain_n_per_m: 1.0  # K_ff = K, static feedforward of r
