joints: 2
buses: [{name: a, interface: sim, max_load: 0.9}, {name: b, interface: sim, max_load: 0.95}]
devices:
  master: {axes: [{bus: a, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}, {bus: a, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: b, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}, {bus: b, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  force_sensor: {bus: b, node: 10, axes: 2, scale: [1.0e-3, 0]}
