# Parameters of the simulator node (docs/nodes.md). Run with
#   ros2 run reentry_id_ros simulator --ros-args --params-file config/simulator.yaml
# Floating-point parameters must be written with a decimal point (10.0, not 10).
simulator:
  ros__parameters:
    use_sim_time: false           # it publishes /clock; paces by wall time
    wind: normal                  # none | normal | strong
    seed: 1                       # same seed, same flight
    duration: 30.0                # s of flight (samples = duration / dt + 1)
    dt: 0.03                      # s, RK4 step = sampling period
    truth_model: reduced          # reduced | full (Keshmiri fit: model-structure error)
    excitation_enabled: true
    excitation_amplitudes: [1.0, 1.0, 1.0]   # deg, elevator aileron rudder, |a| <= 10
    excitation_pulse_width: 0.15  # s, 7 pulse widths must fit in 1.5 s
    sensors: realistic            # realistic (air data + IMU noise, docs/sensors.md) | ideal
    measurement_noise: false      # with sensors ideal: air-data noise on the states (legacy)
    rate: 1.0                     # real-time factor; 0 = as fast as subscribers acknowledge
    flow_batch: 50                # steps between acknowledgement waits (0: never wait)
    ack_timeout: 5.0              # s
    wait_for_subscribers: 1       # start once the identifier (or recorder) listens; start the
                                  # recorder first to record from the first sample
    wait_for_wind_subscribers: 0  # /reentry/wind is for evaluation only
    wait_for_imu_subscribers: 1   # the identifier's default method needs /reentry/imu
    wait_timeout: 60.0            # s, 0 = wait for ever
    start_delay: 0.0              # s
    publish_wind: true
    publish_clock: true
    counts_file: ''               # at the end, {topic: published} as JSON ('' = none)
    vehicle: ''                   # vehicle file (config/vehicles/, docs/vehicles.md); '' = the
                                  # database with truth_model
    control: internal             # internal (the augmentation) | external (the controller node
                                  # on /reentry/surface_commands, docs/control.md)
    command_timeout: 1.0          # s, external: wait for a sample's command, then hold
    fallback_after: 10            # external: samples without a good command, then internal
