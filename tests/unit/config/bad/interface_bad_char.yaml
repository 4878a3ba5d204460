buses: [{name: can0, interface: "can/0"}]
devices:
  master: {axes: [{bus: can0, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: can0, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
