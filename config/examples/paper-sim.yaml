# The paper's §V setup (Franken, Misra, Stramigioli, IROS 2010, Table I) on emulated devices.
# The control and sim values are also the built-in defaults; the file spells them out as a template.
rate_hz: 1000
joints: 1

velocity:
  cutoff_hz: 20            # filtered differentiation, for the PD and the damper
  slow_cutoff_hz: 2        # its quiet path for slow motion (2 stages; off = cutoff_hz alone)

transparency:              # eq. 26
  slave_stiffness: 100     # k_ps, N/m (one value for all joints, or a list per joint)
  slave_damping: 10        # k_ds, N·s/m
  force_scale: 1           # master force = force_scale · measured interaction force

passivity:
  tank:
    initial_energy: 0.01   # J; covers the encoder noise in the first damper strokes
    desired_energy: 0.1    # H_d, J
    limit_torques: true    # never let requested work take the tank below zero
    prediction_margin: 2
  damper:
    alpha: 100             # eq. 1
  estimator:
    kind: multiwindow      # none | paper | exact | windowed | multiwindow
    windows: [50, 200, 1000, 5000]   # samples (multiwindow); a long window credits slow motion, later
    confidence: 0.999      # per hour and joint: the credit stays within tolerance of the truth
    tolerance: 5.0e-4      # J
    window: 50             # samples (windowed; also the energy balance's smoothing)
    noise_margin: 1.0      # noise terms scaled by 1 + noise_margin
  friction:                # of the slave device, per joint (a list) or for all (a map)
    coulomb: 0.1           # b_cs, N
    viscous: 2.0           # b_vs, N·s/m
    quantization_step: 9.58e-5   # encoder step, m
    noise_sigma: 5.0e-4          # AWGN standard deviation, m
  balance:                 # the second bound on the reclaim: the slave's own energy balance
    slave_mass: 0.1        # kg, an upper bound on the moving mass (Table I: m_s)
    conservative_force: 0  # N, bound on gravity or a spring on the joint
  master_encoder:          # the master's encoders (a map for all joints, or a list), for the torque
    quantization_step: 9.58e-5   # limiter's bound on what measurement error can book; absent:
    noise_sigma: 5.0e-4          # taken as the slave's (above)

sim:                       # the emulated plant, user and environment
  duration_s: 20
  substeps: 20             # integration steps per control period
  master: {mass: 0.1, coulomb: 0.0, viscous: 0.1}
  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0}
  # Friction the controller's model does not describe (for master and slave; absent = none):
  #   stribeck: {breakaway: 0.15, velocity: 0.01}  # N at standstill, decaying to coulomb, m/s
  #   coulomb_negative: 0.06                       # N, Coulomb friction for negative velocity
  #   ripple: {amplitude: 0.02, period: 0.005}     # N, m: position-dependent friction
  #   offset: 0.05                                 # N, a constant (conservative) force, like gravity; gravity: {amplitude: 0.5, phase: 1.5708}: amplitude sin(q + phase) (a revolute joint; its model: axes[].load)
  environment: {wall_position: -0.2, stiffness: 20, damping: 100}
  user: {amplitude: 0.25, omega: 1.0}    # q_m(t) = A sin(omega t)
  encoder: {quantization_step: 9.58e-5, noise_sigma: 5.0e-4}
  # The in-process bus's timing (teleopd only; a timed bus at buses[].bitrate, docs/design.md
  # "The timed bus"): the host adapter's latencies and every device's answer to SYNC (one node's
  # own: sim.drives[].response_us, sim.force_sensor.response_us).
  bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}

# ---- teleopd (teleop-sim ignores the sections below) ----------------------------------------

realtime:
  enforce: false           # a development machine: warn, do not refuse, without SCHED_FIFO/mlockall
  priority: 80
  cpu: -1                  # no pinning
  lock_memory: true

# Safety before the buses and devices: the reader refuses a file without them, so a file cut
# short anywhere inside this section is refused, never run with a truncated limit.
safety:
  max_missed_cycles: 3
  max_position_error: 0.5  # m
  max_velocity: 5.0        # m/s
  min_tank_energy: 0.0
  # Each drive cuts its torque when no RPDO comes for this long (its RPDO1 deadline monitoring,
  # CiA 301 0x1400:05, written at start-up; EMCY 0x8250): a stall of teleopd is bounded there.
  # Integer ms, at least 2 periods. The limiter keeps what a torque could draw meanwhile.
  # 20 ms: a development PC without a real-time kernel stalls for a few ms now and then (a real-time
  # PC can take 3). What that costs: the reserve grows with the deadline squared (docs/design.md
  # "Stalls"); at 20 ms and 10 m/s² the §V tracking error goes from 22 to 26 mm.
  drive_deadline_ms: 20
  # m/s²: the §V hand moves at 0.25 m/s²; the slave under a held torque of 1 N accelerates at
  # 10 m/s². Set it from your device (torque limit ÷ moving mass) and your user's hand.
  max_acceleration: 10     # bounds that reserve (off = unknown: then max_velocity, far coarser)
  # Any EMCY with an error from a drive while running is a safe stop, except the classes (the
  # error code's high byte, CiA 301) listed here, which are counted and logged as warnings:
  # emcy_warnings: [0x42]  # e.g. device temperature

# `teleopd calibrate --config FILE --out DIR`: measures friction and encoder noise on each chosen
# axis and writes the passivity.friction fragment with conservative bounds (README "Tuning friction
# and noise"). Before the buses and devices, like safety: a file cut short here is refused.
calibration:
  travel: [-0.15, 0.15]    # m, required: the window each axis stays in (positions as teleopd sees
                           # them: relative to the start in reference.mode relative); clear of the wall
  max_velocity: 0.4        # m/s, required: a stop above it; the velocities top at 0.8 of it
  max_torque: 3.0          # N, required: a stop when the command reaches it
  standstill_s: 10         # phase 1: noise sigma, quantization, drift
  hold: false              # true: hold the position in phase 1 (a joint under gravity)
  # velocities: [0.005, 0.012, 0.03, 0.07, 0.15, 0.32]  # m/s; absent: `levels` log-spaced from 10 sigma/s
  levels: 6
  segment_s: 5.5           # per level and direction; 10 s + 6 x 2 x 5.5 s: about 80 s per axis
  settle_s: 0.5            # after each reversal, before samples count
  acceleration: 5          # m/s², the reference's ramps
  stiffness: 50            # N/m, the velocity loop's PD
  damping: 5               # N·s/m
  contact_force: 0.05      # N: a segment where the force sensor reads more is excluded
  quick: {standstill_s: 3, segment_s: 1.8, levels: 4}   # --quick: about 18 s per axis, wider bounds

buses:
  # "sim": the emulator runs in-process over a memory bus. The load is still checked as for a real
  # 1 Mbit/s bus: SYNC + 2 drives + 1 force TPDO = 800 bits per cycle = 80 % (worst-case stuffing).
  - {name: sim0, interface: sim, bitrate: 1000000, max_load: 0.9, restart_ms: 100}

devices:
  master:
    axes:
      - bus: sim0
        node: 1
        counts_per_unit: 1.0e7       # counts per m: finer than the paper's 9.58e-5 m step, which the
                                     # emulator's encoder model applies in SI (sim.encoder)
        velocity_counts_per_unit: 1.0e7  # 0x606C units per m/s (the emulated drive reports counts/s)
        gear_ratio: 1
        rated_torque_mnm: 10000      # 0x6076: 10 N, so 1 per mille = 0.01 N
        torque_limit_per_mille: 3000 # 30 N
        use_drive_velocity: false    # differentiate positions (velocity.cutoff_hz)
        position_offset: 0
  slave:
    axes:
      - {bus: sim0, node: 2, counts_per_unit: 1.0e7, velocity_counts_per_unit: 1.0e7, gear_ratio: 1,
         limits: {min: -0.4, max: 0.4, wall_margin: 0.02, wall_stiffness: 2000, wall_damping: 20, overtravel: 0.04},
         rated_torque_mnm: 10000, torque_limit_per_mille: 3000, use_drive_velocity: false, position_offset: 0}
  force_sensor:
    bus: sim0
    node: 10
    axes: 1
    raw_type: i32
    first_tpdo: 1
    scale: 0.001             # N per count (1 mN resolution)
    offset: 0

canopen:                   # the defaults, spelled out
  master_node: 127
  master_heartbeat_ms: 50
  drive_heartbeat_ms: 100
  drive_heartbeat_timeout_ms: 300
  drive_consumer_timeout_ms: 200
  sync_timeout_ms: 20
  boot_timeout_ms: 2000
  sdo_timeout_ms: 100
  state_timeout_ms: 500
  # feedback_deadline_us: absent, derived from the bus schedule: the latest feedback + 50 us
  # (--check-config prints the timeline). Set, it may only be later than that.
  write_pdo_mapping: true    # TPDO2 (velocity) is read by no axis: disabled (docs/design.md "CAN schedule")

reference:
  mode: relative           # both devices start at 0

station:                   # the operator's station (teleopctl engage / disengage)
  engage: at_start         # at_start: align, then track, at every start and enable; command: wait
  align: {max_velocity: 0.05, max_acceleration: 0.5, tolerance: 0.002}   # m/s, m/s², m: the
                           # slave's reference moves to the master no faster, tracks within tolerance
  master_damping: 0        # N·s/m on the master while not engaged (0: free)

telemetry:                 # off: no trace files
  csv: ""
  candump: ""
  stats_period_s: 10.0
  status_socket: ""
  flight_recorder_cycles: 2000   # kept in memory, written as last-stop.csv beside the summary at every stop; off: none
# The operator's station (README "The operator's station"; teleopd.yaml(5)):
#   transparency.position_scale: 0.5   # motion scaling: the slave tracks 0.5 · q_m (fixed while running)
#   devices.force_sensor.max_tare: 0.5 # N: tares on, at the start and on `teleopctl tare`; with
#                                      # tare_window_ms (200) and tare_max_velocity (0.01 m/s)
#   station: {engage: input, inputs: {deadman: {axis: master 0, bit: 16}}}   # a switch on the
#                                      # master drive's 0x60FD (TPDO3): pressed engages, released disengages
#   sim.inputs: [{at_s: 1.0, axis: master 0, bit: 16, value: true}]   # the emulator presses it at 1 s
