# PLACEHOLDER
/**:
  ros__parameters:
    scenario:
      name: chain_3_gms
      description: 3-DOF chain with GMS friction on every mass, force on M1, z = r - q3
      duration_s: 60.0  # six command periods, as Examples 6.x
    plant:
      masses_kg: [1.0, 1.0, 1.0]  # M1, M2, M3
      spring_stiffness_n_per_m: 1.0  # K of every link
      damping_n_s_per_m: 1.0  # C of every link
      sample_period_s: 0.001  # h
      discretisation: zoh  # exact zero-order hold of the linear part
      actuated_mass: 1  # the force acts on M1
      performance_mass: 3  # z = r - q3 (noncollocated: two links away)
    friction:
      mass_1:
        model: gms  # package defaults (see below)
      mass_2:
        model: gms  # package defaults
      mass_3:
        model: gms  # package defaults
    command:
      kind: harmonic  # r = 2 sin(0.2 pi t) + sin(0.4 pi t), period 10 s, A = 3 m
      amplitudes_m: [2.0, 1.0]
      frequencies_rad_s: [0.6283185307179586, 1.2566370614359172]  # 2 pi/10, 4 pi/10
      phases_rad: [0.0, 0.0]
    controller:
      order: 8  # n_c
      form: standard  # alpha and R_u in the plant's units
      alpha: 1.0e+13  # P_0 = alpha I
      control_weight: 1.0e-6  # R_u
      filter_mode: numerator  # G_f carries the sampled zeros of u -> z
      filter_pole_rad_s: 1.5  # G_f = N(q) / (q - p)^6, p = exp(-1.5 h_c)
      decimation: 60  # controller at 60 ms, plant at 1 ms
      use_current_sample: true  # z(k), r(k) enter the regressor at lag 0
      exogenous_signal: command  # r, Eq. (19)
