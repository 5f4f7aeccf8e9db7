# PID twin of change_friction_x3.yaml: the same plant, Dahl friction, command, duration and event
# (friction level x3 at t = 40 s: f_C and sigma x3, see that file), with the PID of the settings
# rule (docs/control.md, "Settings from the model", PID: a triple pole at -p, p = 16 omega,
# clipped to 5 .. 100 rad/s; here p = 5.03 rad/s) instead of RCAC. Built once for the nominal
# model, not told of the change.
# Shows: the same change under a fixed-gain loop, for comparison (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_friction_x3_pid
      description: PID twin, Example 5.1's Dahl friction level x3 at t = 40 s (f_C and sigma x3)
      duration_s: 100.0  # two command periods before the change, three after
      events:
        friction_x3:
          at_s: 40.0  # sample 40000, a whole number of command periods
          friction:
            mass_1:
              coulomb_force_n: 3.0  # f_C: 1 -> 3 N
              dahl_stiffness_n_per_m: 2.25  # sigma: 0.75 -> 2.25 N/m (f_C / sigma kept)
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
      kind: harmonic  # r = 5 sin(pi/10 t), period 20 s (Example 5.1)
      amplitudes_m: [5.0]
      frequencies_rad_s: [0.3141592653589793]  # pi/10
      phases_rad: [0.0]
    controller:
      type: pid
      auto_settings: true  # the PID rule derives the gains, filter, feedforward and force bound
