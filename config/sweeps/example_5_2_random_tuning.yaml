# Example 5.2 under random tuning: alpha and the control weight drawn for each of two masses.
# rcac-sweep config/sweeps/example_5_2_random_tuning.yaml --out runs/sweep_5_2_tuning
base: example_5_2
duration_s: 100.0
grid:
  plant.masses_kg: [[1.0], [2.0]]
random:  # the same 16 samples at each mass: 2 x 16 = 32 points
  seed: 1
  samples: 16
  keys:
    controller.alpha: {log_uniform: [1e-3, 1e-1]}
    controller.control_weight: {scale: {log_uniform: [0.25, 4.0]}}  # times the example's 400
