# vcan tier (tests/vcan): the paper's setup with the emulated devices of teleop-vcan-sim on TWO
# buses: the master on vcan0, the slave and the force sensor on vcan1. The scenarios copy this file and fill in @CANDUMP@. Interfaces are the VM's/host's vcan0 and vcan1;
# teleop-vcan-sim gets them with --interface, in this order.
# Expectations the candump checker uses: tests/vcan/configs/two-bus.expect (keep in step). The
# @NAME@ placeholders are filled in by scenarios/timing.sh, the same values in both files.
rate_hz: @RATE_HZ@            # chosen by scenarios/timing.sh from what the machine sustains
joints: 1

velocity:
  cutoff_hz: 20            # filtered differentiation, for the PD and the damper

transparency:              # eq. 26
  slave_stiffness: 100     # k_ps, N/m (one value for all joints, or a list per joint)
  slave_damping: 10        # k_ds, N·s/m
  force_scale: 1           # master force = force_scale · measured interaction force

passivity:
  tank:
    # J. 0.1 (H_d), not the examples' 0.01: the VM's 50 ms RPDO deadline makes the limiter's
    # stall reserve large (a_max h^2 per newton), and with a small tank the slave hardly follows
    # for the first seconds (in virtual time, 6 s at 250 Hz: 122 mm RMS tracking with 0.03 J,
    # 35 mm with 0.1 J). Under TCG most samples are held, and booking each held period at its
    # worst case costs the tank more. The books stay as strict.
    initial_energy: 0.1
    desired_energy: 0.1    # H_d, J
    limit_torques: true    # never let requested work take the tank below zero
    prediction_margin: 2
  damper:
    alpha: 100             # eq. 1
  estimator:
    kind: multiwindow      # none | paper | exact | windowed | multiwindow
    window: 50             # samples
    noise_margin: 1.0      # noise terms scaled by 1 + noise_margin
  friction:                # of the slave device, per joint (a list) or for all (a map)
    coulomb: 0.1           # b_cs, N
    viscous: 2.0           # b_vs, N·s/m
    quantization_step: 9.58e-5   # encoder step, m
    noise_sigma: 5.0e-4          # AWGN standard deviation, m
  balance:                 # the slave's own energy balance (required with a real bus)
    slave_mass: 0.1        # kg, an upper bound on the moving mass (sim.slave.mass)
    conservative_force: 0  # N

sim:                       # the emulated plant, user and environment
  duration_s: 20           # teleop-vcan-sim runs until stopped; teleopd gets --duration
  substeps: 20             # integration steps per control period
  master: {mass: 0.1, coulomb: 0.0, viscous: 0.1}
  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0}
  environment: {wall_position: -0.2, stiffness: 20, damping: 100}
  user: {amplitude: 0.25, omega: 1.0}    # q_m(t) = A sin(omega t)
  encoder: {quantization_step: 9.58e-5, noise_sigma: 5.0e-4}

# ---- teleopd --------------------------------------------------------------------------------

realtime:
  enforce: false           # the VM and CI machines: warn, do not refuse
  priority: 80
  cpu: -1
  lock_memory: false

# The CAN schedule's figures (teleopd --check-config): vcan has no adapter, and the emulated
# devices answer as soon as their process reads the SYNC; that process's own delay is the host's
# scheduling, which scenarios/timing.sh measures and the rate follows (no figure to declare).
buses:
  - {name: bus0, interface: vcan0, bitrate: 1000000, max_load: 0.9, restart_ms: 0, adapter_latency_us: 0}
  - {name: bus1, interface: vcan1, bitrate: 1000000, max_load: 0.9, restart_ms: 0, adapter_latency_us: 0}

devices:
  master:
    axes:
      - {bus: bus0, node: 1, counts_per_unit: 1.0e7, velocity_counts_per_unit: 1.0e7,
         gear_ratio: 1, rated_torque_mnm: 10000,
         torque_limit_per_mille: 3000, use_drive_velocity: false, position_offset: 0,
         response_us: 0}
  slave:
    axes:
      - {bus: bus1, node: 2, counts_per_unit: 1.0e7, velocity_counts_per_unit: 1.0e7,
         gear_ratio: 1, rated_torque_mnm: 10000,
         torque_limit_per_mille: 3000, use_drive_velocity: false, position_offset: 0,
         response_us: 0,
         limits: {min: -0.4, max: 0.4, wall_margin: 0.02, wall_stiffness: 2000, wall_damping: 20, overtravel: 0.04}}
  force_sensor:
    bus: bus1
    node: 10
    response_us: 0
    axes: 1
    raw_type: i32
    first_tpdo: 1
    scale: 0.001
    offset: 0

canopen:
  master_node: 127
  master_heartbeat_ms: 50
  drive_heartbeat_ms: 100
  drive_heartbeat_timeout_ms: 300  # teleopd: drive lost (scenario 2 checks it)
  drive_consumer_timeout_ms: 200   # drives: teleopd lost, motors off (scenario 2 checks it)
  sync_timeout_ms: @SYNC_TIMEOUT_MS@   # drives: SYNC lost; scaled with the period (timing.sh)
  boot_timeout_ms: 5000            # TCG: boots and SDOs take longer than on hardware
  sdo_timeout_ms: 500
  state_timeout_ms: 2000
  feedback_deadline_us: @FEEDBACK_DEADLINE_US@   # half the period (timing.sh)
  write_pdo_mapping: false

reference:
  mode: relative

safety:
  max_missed_cycles: @MAX_MISSED_CYCLES@   # about 100 ms of held feedback at any rate (timing.sh); scenario 2 checks detection against it
  max_position_error: 0.5
  max_velocity: 5.0
  min_tank_energy: 0.0
  drive_deadline_ms: @DRIVE_DEADLINE_MS@   # drives' RPDO deadline (0x1400:05), from the rate (timing.sh); scenario 6 checks it
  max_acceleration: @MAX_ACCELERATION@   # m/s², the stall reserve's bound, from the deadline (timing.sh); checked against the plant

telemetry:
  csv: ""
  candump: "@CANDUMP@"     # filled in by the scenario (make_config)
  stats_period_s: 1.0
  status_socket: ""
