# Example 6.1 over amplitude x{0.2, 1, 5} and frequency x{0.5, 1, 2} with the settings rule
# (controller.auto_settings: the rule's settings replace the bundled ones; README, "2-DOF
# across operating points"). Drop the set section for the bundled settings.
base: example_6_1
duration_s: 60.0
description: Example 6.1, the settings rule over amplitude x frequency
set:
  controller.auto_settings: true
grid:
  command.amplitudes_m: {scale: [0.2, 1, 5]}
  command.frequencies_rad_s: {scale: [0.5, 1, 2]}
