# Setpoint profiles (m/s over s). "ramp" points are joined linearly, "steps" points hold
# their value until the next point. Shapes after the paper's Fig. 6 (left: ramps, right: steps).
paper_ramp:
  kind: ramp
  points: [[0, 0.0], [5, 0.0], [15, 2.0], [25, 2.0], [45, -2.0], [55, -2.0], [65, 0.0], [70, 0.0]]
paper_steps:
  kind: steps
  points: [[0, 0.0], [5, 1.0], [15, 2.0], [25, -1.0], [35, -2.0], [45, 1.0], [55, 0.0], [60, 0.0]]
