buses: [{name: sim0, interface: sim, max_load: 0.9}]
devices:
  master: {axes: [{bus: sim0, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: sim0, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}

safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5.0, min_tank_energy: 0.0, drive_deadline_ms: 20}
telemetry: {flight_recorder_cycles: 2.5}
