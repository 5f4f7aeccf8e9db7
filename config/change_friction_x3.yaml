# A world that changes mid-run (not in the paper): Example 5.1's plant and Dahl friction, whose
# friction level triples at t = 40 s, two command periods in. RCAC with the settings rule
# (docs/control.md, "Settings from the model": no hand tuning) is built once for the nominal
# model and is not told of the change; its twin change_friction_x3_pid.yaml runs the PID rule.
# "Level x3" scales the whole Dahl force curve: f_C and sigma both x3, so F(x) = 3 F_old(x) for
# the same motion (Eq. (6) with epsilon = 1: F = f_C (1 - exp(-sigma x / f_C)) from rest) and
# the presliding distance f_C / sigma stays 1.33 m. Scaling f_C alone would also make the
# presliding three times softer (4 m), a change of shape, not of level.
# Shows: how far each controller's error moves when friction it does not model triples, and how
# fast it comes back (docs/changes.md).
/**:
  ros__parameters:
    scenario:
      name: change_friction_x3
      description: Example 5.1's Dahl friction level x3 at t = 40 s (f_C and sigma x3)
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
      type: rcac
      auto_settings: true  # the rule derives the force bound, R_u and alpha (no hand tuning)
