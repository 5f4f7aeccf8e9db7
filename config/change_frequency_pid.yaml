# PID twin of change_frequency.yaml: the same plant, Dahl friction, duration and command step
# (pi/10 -> 3 pi/10 rad/s at t = 40 s, r continuous there, see that file), with the PID of the
# settings rule (docs/control.md, "Settings from the model", PID: a triple pole at -p, p = 16
# omega clipped to 5 .. 100 rad/s) instead of RCAC. The rule reads the first command: p = 5.03
# rad/s, where the new tone would have asked for 15.1 rad/s.
# Shows: the same step under a fixed-gain loop, for comparison (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_frequency_pid
      description: PID twin, Example 5.1's plant, command pi/10 -> 3 pi/10 rad/s at t = 40 s
      duration_s: 100.0  # two command periods before the step, nine after
      events:
        frequency_x3:
          at_s: 40.0  # sample 40000, two old periods and six new ones from t = 0: r continuous
          command:
            frequencies_rad_s: [0.9424777960769379]  # 3 pi/10
    plant:
      masses_kg: [1.0]  # M
      spring_stiffness_n_per_m: 1.0  # K
      damping_n_s_per_m: 2.0  # C
      sample_period_s: 0.001  # h
      discretisation: zoh  # exact zero-order hold of the linear part
    friction:
      mass_1:
        model: dahl
        dahl_stiffness_n_per_m: 0.75  # sigma
        coulomb_force_n: 1.0  # f_C
        dahl_shape_exponent: 1.0  # epsilon
    command:
      kind: harmonic  # r = 5 sin(pi/10 t), period 20 s (Example 5.1), until the step
      amplitudes_m: [5.0]
      frequencies_rad_s: [0.3141592653589793]  # pi/10
      phases_rad: [0.0]
    controller:
      type: pid
      auto_settings: true  # the PID rule derives the gains, filter, feedforward and force bound
