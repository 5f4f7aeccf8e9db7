# A world that changes mid-run (not in the paper): Example 5.1's plant and Dahl friction, whose
# command steps from pi/10 to 3 pi/10 rad/s (period 20 s -> 6.67 s) at t = 40 s. The step is at
# two whole old periods: pi/10 40 = 4 pi and 3 pi/10 40 = 12 pi, so with phase 0 r is continuous
# there (r = 0 both sides) and its slope triples (5 pi/10 -> 15 pi/10 m/s). RCAC with the
# settings rule (docs/control.md, "Settings from the model": no hand tuning) is built for the
# first command (the rule reads it at load) and is not told of the step; its twin
# change_frequency_pid.yaml runs the PID rule (p from the first command too).
# Shows: how each controller follows a command three times faster than the one it was set for
# (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_frequency
      description: Example 5.1's plant, command pi/10 -> 3 pi/10 rad/s at t = 40 s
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
      type: rcac
      auto_settings: true  # the rule derives the force bound, R_u and alpha (no hand tuning)
