# hydrodrive_ros parameters: one file for all nodes (ROS 2 params-file format) and for the
# pure-Python core (hydrodrive_ros.parameters reads the "/**" section).
# Units: u in [-1, 1]; engine speed in rev/s (rpm / 60); wheel speed in m/s;
# position and backlash in m of wheel travel; K in m per engine rev (K*u*omega is a speed).
/**:
  ros__parameters:
    sample_time: 0.1            # s, controller period and model sample time (paper: 100 ms)
    wheel_names: [wheel_1, wheel_2, wheel_3, wheel_4]
    # Table 1 of the paper. delay: total transfer delay (s); k_noise: eq. 3.
    wheel_1: {K: 0.162, a: 0.724, backlash: 0.719, delay: 0.1, k_noise: 0.039}
    wheel_2: {K: 0.162, a: 0.723, backlash: 0.730, delay: 0.1, k_noise: 0.039}
    wheel_3: {K: 0.164, a: 0.769, backlash: 0.587, delay: 0.1, k_noise: 0.039}
    wheel_4: {K: 0.164, a: 0.771, backlash: 0.606, delay: 0.1, k_noise: 0.039}
    encoder:
      pulses_per_rev: 2500        # single channel, no direction
      wheel_circumference: 4.7    # m of travel per wheel revolution
    control:
      k_i_stiff: 0.16             # eq. 6, per sample, u per (m/s)
      k_i_soft: 0.04              # eq. 7
      epsilon: 0.005              # eq. 5, smallest |u| in a stiff mode
      schedule_rpm: 745.0         # rpm at which the gains hold; feedback scaled by schedule_rpm/rpm
    engine:
      idle_rpm: 740.0
      max_rpm: 2500.0
controller:
  ros__parameters:
    mode: closed_loop             # closed_loop (speed control) | open_loop (play open_loop_file)
    variant: three_mode           # three_mode (the paper) | stiff | soft; read-only
    max_speed: 4.0                # m/s, |setpoint| limit (clamped, reported); open loop aborts beyond it
    max_accel: 10.0               # m/s^2, limit on setpoint changes
    setpoint_timeout: 0.5         # s without a setpoint before it ramps to zero ...
    timeout_decel: 1.0            # ... at this deceleration, m/s^2
    encoder_timeout: 0.3          # s, older encoder data -> neutral
    engine_timeout: 0.3           # s, older engine speed -> neutral
    diagnostics_period: 1.0       # s between /diagnostics messages when nothing changes
    open_loop_file: ""            # experiment CSV (t,u,engine_rpm) from ./run experiment
    open_loop_wheels: [wheel_1, wheel_2, wheel_3, wheel_4]
