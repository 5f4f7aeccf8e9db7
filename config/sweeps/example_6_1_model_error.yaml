# Example 6.1 with the settings rule computed from a nominal model whose masses and
# stiffness are off by -30 % / +30 % (the plant is the example's; README, "2-DOF across
# operating points").
base: example_6_1
duration_s: 60.0
description: Example 6.1, the settings rule with a wrong nominal model
set:
  controller.auto_settings: true
grid:
  controller.nominal_model.mass_scale: [0.7, 1.0, 1.3]
  controller.nominal_model.stiffness_scale: [0.7, 1.0, 1.3]
