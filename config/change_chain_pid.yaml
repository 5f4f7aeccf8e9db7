# PID twin of change_chain.yaml: the same 2-DOF chain, LuGre friction, command, duration and event
# (M2 x2 at t = 60 s), with a PID on z = r - q2 instead of RCAC. A chain has no PID rule
# (core/controllers/pid_rule.py: u -> q2 has more poles than a PID places), so the gains are
# hand-tuned, on the chain before the change: T_f = 10 ms, K_ff = K, the force limit and the
# integral clamp at the RCAC chain rule's starting limit (117.4 N); 60 s runs without the event
# over K_p in {1, 3, 10, 30, 100, 200, 300, 1000}, K_i in {0, 1, 3, 10, 30, 100}, K_d in {0, 1,
# 3, 10, 30, 100, 200, 300, 1000, 3000} (not every combination: a coarse grid, then one around
# the best). Criterion: least RMS z / A over the last period with no saturated sample in it;
# K_i = 0 gave 9.74e-3, K_i = 10 9.84e-3: within 2 %, the one with an integral action.
# Chosen: RMS z / A 9.84e-3, 5 % band from 3.0 s (RCAC's rule: 2.07e-3 before its event).
# Shows: the same change under a fixed-gain loop, for comparison (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_chain_pid
      description: PID twin, Example 6.1's 2-DOF chain, M2 x2 (1 -> 2 kg) at t = 60 s
      duration_s: 120.0  # six command periods before the change, six after
      events:
        payload_x2:
          at_s: 60.0  # sample 60000, a whole number of command periods
          plant:
            masses_kg: [1.0, 2.0]  # M1 kept, M2: 1 -> 2 kg
    plant:
      masses_kg: [1.0, 1.0]  # M1, M2
      spring_stiffness_n_per_m: 1.0  # K
      damping_n_s_per_m: 1.0  # C
      sample_period_s: 0.001  # h
      discretisation: zoh  # exact zero-order hold of the linear part
    friction:
      mass_1:
        model: lugre  # F_f1
        bristle_stiffness_n_per_m: 1.0e+5  # sigma_1
        bristle_damping_n_s_per_m: 316.22776601683796  # sigma_2 = sqrt(1e5)
        viscous_n_s_per_m: 0.4  # sigma_3
        coulomb_force_n: 1.0  # f_C
        stiction_force_n: 1.5  # f_s
        stribeck_velocity_mps: 0.001  # v_s
      mass_2:
        model: lugre  # F_f2
        bristle_stiffness_n_per_m: 1.0e+5  # sigma_1
        bristle_damping_n_s_per_m: 316.22776601683796  # sigma_2 = sqrt(1e5)
        viscous_n_s_per_m: 1.0  # sigma_3
        coulomb_force_n: 1.0  # f_C
        stiction_force_n: 1.5  # f_s
        stribeck_velocity_mps: 0.001  # v_s
    command:
      kind: harmonic  # r = 3 sin(0.4 pi t) + 2 sin(0.6 pi t), period 10 s (Example 6.1)
      amplitudes_m: [3.0, 2.0]
      frequencies_rad_s: [1.2566370614359172, 1.8849555921538759]  # 4 pi/10, 6 pi/10
      phases_rad: [0.0, 0.0]
    controller:  # hand-tuned: a chain has no PID rule (core/controllers/pid_rule.py)
      type: pid
      proportional_gain_n_per_m: 100.0  # K_p
      integral_gain_n_per_m_s: 10.0  # K_i
      derivative_gain_n_s_per_m: 300.0  # K_d
      derivative_filter_time_s: 0.01  # T_f
      derivative_source: error  # rate of e = r - q2
      feedforward_gain_n_per_m: 1.0  # K_ff = K: the static force K r that holds q2 = r
      saturation_enabled: true
      force_limit_n: 117.3824374701019  # the RCAC chain rule's starting limit (rcac-settings)
      integral_min_n: -117.3824374701019  # the integral clamped at the force limit
      integral_max_n: 117.3824374701019
      antiwindup: conditional_integration
