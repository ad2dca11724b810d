# Setpoint profiles (m/s over s). "ramp" points are joined linearly, "steps" points hold
# their value until the next point. Shapes after the paper's Fig. 6 (left: ramps, right: steps).
paper_ramp:
  kind: ramp
  points: [[0, 0.0], [5, 0.0], [15, 2.0], [25, 2.0], [45, -2.0], [55, -2.0], [65, 0.0], [70, 0.0]]
paper_steps:
  kind: steps
  points: [[0, 0.0], [5, 1.0], [15, 2.0], [25, -1.0], [35, -2.0], [45, 1.0], [55, 0.0], [60, 0.0]]
# Held-out profile of the control benchmark (bench/bench_control.py): other ramp slopes
# (0.25 .. 1 m/s^2), other step sizes (0.6 .. 2.4 m/s), 5 sign changes.
heldout_ramps:
  kind: ramp
  points: [[0, 0.0], [3, 0.0], [5, 1.0], [12, 1.0], [16, -1.0], [22, -1.0], [23.5, -2.5], [30, -2.5], [36, 0.5], [42, 0.5], [44, 0.0], [47, 0.0]]
heldout_steps:
  kind: steps
  points: [[0, 0.0], [3, -0.8], [11, -1.8], [19, 0.6], [27, 2.2], [35, 1.4], [43, -1.2], [51, 0.0], [55, 0.0]]
heldout_ramp_step:
  kind: join
  parts: [heldout_ramps, heldout_steps]
