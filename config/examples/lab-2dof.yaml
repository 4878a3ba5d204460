# teleopd for a two-joint master-slave pair on real CiA 402 drives: a template for the lab.
# Master drives on can0, slave drives and the force sensor on can1. Values marked SET are this
# lab's hardware: take them from the drive and sensor data sheets (or identify them), then run
#   teleopd --check-config /etc/teleopd/teleopd.yaml
# which prints the bus loads, the count -> SI scales and the estimator settings it derives.
# Units: joint positions in rad (rotary joints; m for linear ones), torques in N·m (N).

rate_hz: 1000              # control and SYNC rate
joints: 2                  # one master axis and one slave axis per joint

velocity:
  cutoff_hz: 20
  slow_cutoff_hz: 2

transparency:
  slave_stiffness: [40, 40]  # k_ps per joint, N·m/rad (SET: start low, raise while stable)
  slave_damping: [2, 2]      # k_ds, N·m·s/rad
  force_scale: [1, 1]        # master torque = force_scale · measured interaction torque

passivity:
  tank:
    initial_energy: 0.01
    desired_energy: 0.1    # H_d, J
    limit_torques: true    # keep on with real hardware
    prediction_margin: 2
  damper:
    alpha: 100
  estimator:
    kind: multiwindow
    window: 50             # samples (50 ms at 1 kHz)
    noise_margin: 1.0
  friction:                # of the SLAVE joints, SET from an identification run (joint side)
    - {coulomb: 0.05, viscous: 0.02, quantization_step: 7.67e-6, noise_sigma: 5.0e-6}
    - {coulomb: 0.05, viscous: 0.02, quantization_step: 7.67e-6, noise_sigma: 5.0e-6}
    # quantization_step = 1 / (counts_per_unit · gear_ratio) below; noise_sigma: the standard
    # deviation of the position at standstill (record it with the drives enabled at zero torque).
    # Underestimating either makes the reclaimed energy non-conservative.
  balance:                 # the second bound on the reclaim: the slave joints' own energy balance
    - {slave_mass: 0.02, conservative_force: 0.0}   # SET: upper bounds, joint side (kg·m², N·m):
    - {slave_mass: 0.02, conservative_force: 0.0}   # inertia incl. the motor's x gear², gravity torque

realtime:
  enforce: true            # refuse to run without SCHED_FIFO, mlockall and the CPU pinning
  priority: 80             # SCHED_FIFO 1..99; above the CAN interrupt threads' default 50
  cpu: 1                   # SET: an isolated core (isolcpus=1 nohz_full=1 on the kernel command line)
  lock_memory: true

# Safety before the buses and devices: the reader refuses a file without them, so a file cut
# short anywhere inside this section is refused, never run with a truncated limit.
safety:
  max_missed_cycles: 3       # feedback held at most 3 periods, then safe stop
  max_position_error: 0.5    # rad between master and slave
  max_velocity: 3.0          # rad/s
  min_tank_energy: 0.0
  # Each drive cuts its torque when no RPDO comes for this long (its RPDO1 deadline monitoring,
  # CiA 301 0x1400:05, written at start-up; EMCY 0x8250): a stall of teleopd is bounded there.
  # Integer ms, at least 2 periods. The limiter keeps what a torque could draw meanwhile.
  drive_deadline_ms: 3
  max_acceleration: 50       # rad/s², the hand at the master included: bounds that reserve (off = unknown)
  # require_calibrated_drive: true  # refuse a slave drive other than passivity.friction.calibrated_on
  # Any EMCY with an error from a drive while running is a safe stop, except the classes (the
  # error code's high byte, CiA 301) listed here, which are counted and logged as warnings:
  # emcy_warnings: [0x42]  # e.g. device temperature

# `teleopd calibrate --config FILE --out DIR`: measures friction and encoder noise on each chosen
# axis and writes the passivity.friction fragment with conservative bounds (README "Tuning friction
# and noise"). Before the buses and devices, like safety: a file cut short here is refused.
calibration:
  travel: [-0.5, 0.5]      # SET: rad, required: the window each joint stays in (relative to the start)
  max_velocity: 1.0        # SET: rad/s, required: a stop above it; the velocities top at 0.8 of it
  max_torque: 2.0          # SET: N·m, required: a stop when the command reaches it
  standstill_s: 10         # phase 1: noise sigma, quantization, drift
  hold: false              # true: hold the position in phase 1 (a joint under gravity)
  levels: 6                # velocities log-spaced from 10 sigma/s (or give `velocities: [...]`)
  segment_s: 5.5           # per level and direction: about 80 s per axis
  gravity: false           # true: fit the load's gravity sine too (needs >= 0.5 rad of travel)
  acceleration: 5          # rad/s²
  stiffness: 20            # SET: N·m/rad, the velocity loop's PD
  damping: 1               # SET: N·m·s/rad
  contact_force: 0.2       # N: a segment where the force sensor reads more is excluded
  quick: {standstill_s: 3, segment_s: 1.8, levels: 4}

buses:
  # Worst-case load at 1 kHz (with bit stuffing): SYNC 55 bits + 210 per drive (TPDO1, RPDO1;
  # TPDO2 is disabled at boot: no axis uses its drive's velocity) + 135 for the force sensor's TPDO:
  #   can0: 55 + 2·210       = 475 bits per cycle = 47.5 % of 1 Mbit/s
  #   can1: 55 + 2·210 + 135 = 610 bits per cycle = 61 % (84 % with TPDO2, which nobody would read)
  # --check-config also analyses each bus's schedule (worst-case end of every frame after SYNC).
  # Real frames stuff fewer bits than the worst case, and only cyclic traffic runs on these buses,
  # so the limit is 90 %. A third joint per bus does not fit at 1 kHz: add a bus.
  - {name: can0, interface: can0, bitrate: 1000000, max_load: 0.9, restart_ms: 100}
  - {name: can1, interface: can1, bitrate: 1000000, max_load: 0.9, restart_ms: 100}

devices:
  # The force sensor first: the reader requires the axes after it, so a file cut short before the
  # last axis is refused, and a cut can never drop the (optional) sensor.
  force_sensor:              # reports each slave joint's interaction torque, joint order
    bus: can1
    node: 10                 # SET
    response_us: [100, 200]  # SET: us from the SYNC to its TPDO, [best, worst] (data sheet)
    axes: 2                  # one per joint
    raw_type: i32            # SET: two i32 in one 8-byte TPDO (the sensor's data sheet or EDS)
    first_tpdo: 1            # SET: its first TPDO with forces (its PDO mapping)
    scale: [1.0e-4, 1.0e-4]  # SET: N·m per raw count (calibration sheet)
    offset: [0, 0]           # SET: N·m, the reading at no load
  master:
    axes:
      - bus: can0
        node: 1                      # SET: the drive's node id (DIP switches or its own config tool)
        counts_per_unit: 2607.594    # SET: encoder counts per motor rad (16384 counts/rev / 2π)
        velocity_counts_per_unit: 2607.594  # SET: 0x606C units per motor rad/s (the drive's velocity
                                     # unit: counts/s = counts_per_unit, rpm = 9.549)
        gear_ratio: 50               # SET: motor rad per joint rad; negative reverses the axis
        rated_torque_mnm: 180        # SET: object 0x6076, mN·m (motor side)
        torque_limit_per_mille: 1000 # 100 % of rated = 0.18 N·m motor = 9 N·m at the joint
        use_drive_velocity: false    # true: use 0x606C instead of differentiating positions
        response_us: [100, 200]      # SET: us from the SYNC to its TPDOs, [best, worst] (the drive
                                     # manual: 150 +- 50 here); --check-config analyses the bus with it
        position_offset: 0           # rad, added to the measured joint position (absolute mode)
        # Real-drive setup (each optional; README "Bringing up a real drive"):
        # identity: {vendor: 0x000000FB, product: 0x63050000}   # 0x1018 must match (any of
        #                                # vendor, product, revision, serial); read and logged anyway
        # sdo:                           # written at boot after the PDO mapping, each read back
        #   - {index: 0x3001, sub: 1, type: u16, value: 800}     # e.g. a current-loop gain
        #   - {index: 0x2200, sub: 0, type: u8, value: 0}        # the drive's own friction
        #                                # compensation OFF: the tank already books friction
        # eds: drives/epos4.eds          # --check-config checks the mapping and sdo: against it
      - {bus: can0, node: 2, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,
         gear_ratio: 50, rated_torque_mnm: 180, torque_limit_per_mille: 1000,
         response_us: [100, 200]}
  slave:
    axes:
      # SET limits: each joint's travel, rad, as teleopd sees the position (absolute: the drive's
      # plus position_offset). A soft wall (wall_stiffness N·m/rad, wall_damping N·m·s/rad) starts
      # wall_margin inside each limit; past a limit by more than overtravel is a safe stop. Required
      # on every slave axis (`limits: off` says there are none); --check-config prints how far the
      # wall lets the joint overtravel under the full torque (docs/design.md "Walls at the joint limits").
      # With use_drive_velocity: true on a slave axis, upper bounds of that velocity's error may be
      # declared (both or neither), for the energy balance: velocity_noise_sigma (joint rad/s) and
      # velocity_lag_ms (the drive's velocity filter). Too low credits energy never dissipated.
      - {bus: can1, node: 3, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,
         gear_ratio: 50, rated_torque_mnm: 180, torque_limit_per_mille: 1000,
         response_us: [100, 200],
         limits: {min: -1.5, max: 1.5, wall_margin: 0.1, wall_stiffness: 100, wall_damping: 1, overtravel: 0.15}}
      - {bus: can1, node: 4, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,
         gear_ratio: 50, rated_torque_mnm: 180, torque_limit_per_mille: 1000,
         response_us: [100, 200],
         limits: {min: -1.5, max: 1.5, wall_margin: 0.1, wall_stiffness: 100, wall_damping: 1, overtravel: 0.15}}

canopen:
  master_node: 127           # teleopd's own node id: its heartbeat, which the drives watch
  master_heartbeat_ms: 50
  drive_heartbeat_ms: 100    # written to each drive's 0x1017
  drive_heartbeat_timeout_ms: 300
  drive_consumer_timeout_ms: 200  # written to 0x1016: the drives stop without teleopd's heartbeat
  boot_timeout_ms: 2000
  sdo_timeout_ms: 100
  state_timeout_ms: 500
  # feedback_deadline_us: absent, derived from the bus schedule: the latest feedback + 50 us
  # (--check-config prints the timeline). Set, it may only be later than that.
  write_pdo_mapping: true    # write the default TPDO1/TPDO2/RPDO1 mapping at start-up
  # cob_ids: {tpdo1: 0x180, rpdo1: 0x200}   # only if the drives do not use the CiA 301 defaults

reference:
  mode: relative             # positions relative to those at start; absolute uses the drives'

station:                     # the operator's station (teleopctl engage / disengage)
  engage: at_start           # command: start disengaged (slave held, master free) until engage
  align: {max_velocity: 0.1, max_acceleration: 1.0, tolerance: 0.005}   # rad/s, rad/s², rad
  master_damping: 0          # N·m·s/rad on the master while not engaged (0: free)

telemetry:
  csv: /var/log/teleopd/trace.csv
  candump: /var/log/teleopd/can.log
  stats_period_s: 1.0
  status_socket: /run/teleopd/teleopd.sock

# A joint under gravity or a constant load: add to its axis (devices.<side>.axes[i])
#   load: {offset: 0, gravity: {amplitude: 1.2, phase: 1.5708}, error_bound: 0.1}   # N·m, rad
# the load's torque offset + amplitude sin(q + phase) (phase pi/2: q = 0 is the arm horizontal) and
# the largest error of that model on the travel. Its feed-forward holds the load, booked in the
# tank; the slave's energy balance counts the model's potential as stored and takes error_bound off
# (teleopd.yaml(5), docs/design.md "Gravity and constant loads").
# The operator's station (README "The operator's station"; teleopd.yaml(5)):
#   transparency.position_scale: [0.5, 0.5]  # motion scaling, per joint (fixed while running)
#   devices.force_sensor.max_tare: 0.5       # N·m: tares on (at the start, `teleopctl tare`), averaged
#                                            # over tare_window_ms (200) below tare_max_velocity (0.01 rad/s)
