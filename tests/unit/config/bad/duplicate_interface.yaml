buses: [{name: a, interface: can0}, {name: b, interface: can0}]
devices:
  master: {axes: [{bus: a, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: b, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
