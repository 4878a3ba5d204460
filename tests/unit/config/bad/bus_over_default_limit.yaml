buses: [{name: can0, interface: can0}]
devices:
  master: {axes: [{bus: can0, node: 1, counts_per_unit: 1.0e7, velocity_counts_per_unit: 1.0e7, gear_ratio: 1, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: can0, node: 2, counts_per_unit: 1.0e7, velocity_counts_per_unit: 1.0e7, gear_ratio: 1, rated_torque_mnm: 10000}]}
realtime: {cpu: -1}
transparency: {slave_stiffness: 100}
passivity:
  friction: {coulomb: 0.1, viscous: 2.0, quantization_step: 9.58e-5, noise_sigma: 5.0e-4}
  balance: {slave_mass: 0.1, conservative_force: 0}

safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5.0, min_tank_energy: 0.0, drive_deadline_ms: 3}
