# Example 5.2 over command amplitude x mass: does RCAC still track with the bundled tuning?
# rcac-sweep config/sweeps/example_5_2_amplitude_mass.yaml --out runs/sweep_5_2_amplitude_mass
base: example_5_2
description: Example 5.2, command amplitude x0.1 .. x10 against the mass 0.2 .. 5 kg
duration_s: 100.0  # five command periods, as the example
grid:  # 4 x 3 points; the heat map puts the first key along x
  command.amplitudes_m: {scale: [0.1, 1, 3, 10]}  # times the example's 5 m
  plant.masses_kg: [[0.2], [1.0], [5.0]]
