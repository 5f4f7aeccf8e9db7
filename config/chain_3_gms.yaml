# 3-DOF chain wall-(K, C)-M1-(K, C)-M2-(K, C)-M3 with generalized Maxwell-slip (GMS) friction on
# every mass; force on M1, performance z = r - q3 (noncollocated, two links from the force).
# Not in the paper: an extension of its Section VI (two masses, LuGre / Maxwell-slip) to three
# masses and the GMS model; the command keeps the 10 s period of the paper's examples.
# Controller found by bench/tune_chain.py (staged sweep from the 2-DOF settings of
# example_6_1.yaml; 262 runs of 60 s and 6 of 120 s, 20 s wall). Criterion: least RMS z / A
# over the last period of a 60 s run with peak |u| after 1 s <= 200 N and no non-finite stop,
# feasible at 120 s too.
# Reaches (60 s): RMS z / A 7.77e-3, max |z| / A 2.39e-2 (last period); 5 % band from 22.2 s,
# never inside the 1 % band; peak |u| 184.8 N, also after 1 s (a pulse at each reversal of M3,
# twice a period, not a start-up transient); RMS u 25.5 N. Over 120 s it holds: RMS z / A
# 7.42e-3, max |z| / A 2.22e-2, RMS u 23.5 N, same peak (300 s: 7.44e-3). The 2-DOF settings
# (decimation 36, omega_f 3 rad/s, R_u 3e-6, alpha 1e10, n_c 5, exogenous q1) give 2.99e-2.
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
        model: gms  # defaults on every mass: the package's LuGre levels of Examples 5.2 / 6.x,
        # F_C 1 N, F_S 1.5 N, v_s 1 mm/s, delta 2, sigma_2 0.4 N s/m; k_i (4, 3, 2, 1)e4 N/m
        # (presliding stiffness 1e5 N/m = LuGre's sigma_1), alpha_i (0.1, 0.2, 0.3, 0.4),
        # C 1000 N/s (slide relaxation 1-1.5 ms)
      mass_2:
        model: gms  # defaults, as mass_1
      mass_3:
        model: gms  # defaults, as mass_1
    command:
      kind: harmonic  # r = 2 sin(0.2 pi t) + sin(0.4 pi t), period 10 s, A = 3 m
      amplitudes_m: [2.0, 1.0]
      frequencies_rad_s: [0.6283185307179586, 1.2566370614359172]  # 2 pi/10, 4 pi/10
      phases_rad: [0.0, 0.0]
    controller:  # bench/tune_chain.py; 2-DOF value (example_6_1.yaml) in brackets
      order: 8  # n_c [5]; 5: 1.2e-2 with 459 N, 12: 8.0e-3 with 163 N
      form: standard  # alpha and R_u in the plant's units (h_c = 60 ms: g_lead = -5.2e-7)
      alpha: 1.0e+13  # P_0 = alpha I [1e10]; 1e10 .. 1e14 all give 7.8e-3 .. 8.8e-3
      control_weight: 1.0e-6  # R_u [3e-6]; lower tracks closer but breaks the 200 N bound
      filter_mode: numerator  # G_f carries the sampled zeros of u -> z (one near -9.5)
      filter_pole_rad_s: 1.5  # G_f = N(q) / (q - p)^6, p = exp(-1.5 h_c) [3]; 5: diverges
      decimation: 60  # controller at 60 ms, plant at 1 ms [36]; 36: 7.8e-3 but 418 N
      use_current_sample: true  # z(k), r(k) enter the regressor at lag 0 (as 6.x)
      exogenous_signal: command  # r, Eq. (19) [q1, Eq. (34)]; q1 here: 1.8e-2
