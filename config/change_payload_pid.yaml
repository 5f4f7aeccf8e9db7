# PID twin of change_payload.yaml: the same LuGre plant, command, duration and event (mass x2 at
# t = 40 s), with the PID of the settings rule (docs/control.md, "Settings from the model", PID:
# a triple pole at -p, p = 16 omega clipped to 5 .. 100 rad/s; here p = 5.03 rad/s for the
# nominal M = 1 kg) instead of RCAC. Built once for the nominal model, not told of the change.
# Shows: the same change under a fixed-gain loop, for comparison (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_payload_pid
      description: PID twin, Example 5.4's LuGre plant, mass x2 (1 -> 2 kg) at t = 40 s
      duration_s: 100.0  # two command periods before the change, three after
      events:
        payload_x2:
          at_s: 40.0  # sample 40000, a whole number of command periods
          plant:
            masses_kg: [2.0]  # M: 1 -> 2 kg
    plant:
      masses_kg: [1.0]  # M
      spring_stiffness_n_per_m: 2.0  # K
      damping_n_s_per_m: 1.0  # C
      sample_period_s: 0.001  # h
      discretisation: zoh  # exact zero-order hold of the linear part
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
      kind: harmonic  # r = 5 sin(pi/10 t), period 20 s (Example 5.4)
      amplitudes_m: [5.0]
      frequencies_rad_s: [0.3141592653589793]  # pi/10
      phases_rad: [0.0]
    controller:
      type: pid
      auto_settings: true  # the PID rule derives the gains, filter, feedforward and force bound
