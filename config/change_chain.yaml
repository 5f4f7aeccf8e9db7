# A world that changes mid-run (not in the paper): Example 6.1's 2-DOF chain
# wall-(K, C)-M1-(K, C)-M2 with LuGre friction on both masses, force on M1, z = r - q2, whose far
# mass M2 doubles at t = 60 s (a payload on the mass that is tracked, two links from the force).
# RCAC with the chain's settings rule (docs/control.md, "Settings from the model": no hand
# tuning) is built once for the nominal M2 = 1 kg and is not told of the change.
# Shows: RCAC re-learning a noncollocated loop whose slow mode moves (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_chain
      description: Example 6.1's 2-DOF chain, M2 x2 (1 -> 2 kg) at t = 60 s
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
    controller:
      type: rcac
      auto_settings: true  # the chain rule derives the structure, force bound, R_u and alpha
