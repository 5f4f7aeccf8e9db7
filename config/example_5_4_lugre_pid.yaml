# PID baseline for Example 5.4, LuGre case: example_5_4_lugre.yaml with only the controller
# replaced (same plant, friction, command, duration). Written by bench/tune_pid.py --write.
# Rule: triple closed-loop pole at -p for the nominal plant M s^2 + C s + K (friction is the
# disturbance the integral rejects): K_d = 3 p M - C, K_p = 3 p^2 M - K, K_i = p^3 M, K_ff = K.
# Sweep, 100 s runs: p in {2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150} rad/s, T_f in {1, 2, 5,
# 10} ms. Criterion: least RMS z / A (last period) with the 1 % band reached, peak |u| <= 393.8 N
# and peak |u| after 1 s <= 64.8 N (the RCAC run's), nominal phase margin >= 45 deg; ties within
# 1 %: the larger margin.
# Chosen: p = 70 rad/s, T_f = 1 ms: RMS z / A 1.373e-06, t 1 % 0.000 s, peak |u| 318.7 N, peak
# |u| after 1 s 10.76 N, RMS u 7.172 N, phase margin 53.3 deg.
/**:
  ros__parameters:
    scenario:
      name: example_5_4_lugre_pid
      description: PID baseline for Example 5.4 (C = 1, K = 2) with LuGre friction (Fig. 7)
      duration_s: 100.0  # not printed in the paper: five command periods
    plant:
      masses_kg: [1.0]  # M
      spring_stiffness_n_per_m: 2.0  # K
      damping_n_s_per_m: 1.0  # C
      sample_period_s: 0.001  # h
      discretisation: zoh  # paper: forward Euler, Eqs. (12)-(17); 'euler' is available
    friction:
      mass_1:
        model: lugre
        bristle_stiffness_n_per_m: 1.0e+5  # sigma_1
        bristle_damping_n_s_per_m: 316.22776601683796  # sigma_2 = sqrt(1e5)
        viscous_n_s_per_m: 0.4  # sigma_3
        coulomb_force_n: 1.0  # f_C
        stiction_force_n: 1.5  # f_s
        stribeck_velocity_mps: 0.001  # v_s
    command:
      kind: harmonic  # r = 5 sin(pi/10 t)
      amplitudes_m: [5.0]
      frequencies_rad_s: [0.3141592653589793]  # pi/10
      phases_rad: [0.0]
    controller:
      type: pid  # triple pole at -p, p = 70 rad/s
      proportional_gain_n_per_m: 14698.0  # K_p = 3 p^2 M - K
      integral_gain_n_per_m_s: 343000.0  # K_i = p^3 M
      derivative_gain_n_s_per_m: 209.0  # K_d = 3 p M - C
      derivative_filter_time_s: 0.001  # T_f
      derivative_source: error  # rate of e = r - y
      feedforward_gain_n_per_m: 2.0  # K_ff = K, static feedforward of r
