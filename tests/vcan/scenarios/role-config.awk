# awk -v role=master|slave -f role-config.awk CONFIG: a role local config cut to one side's
# devices, as a role master or slave config lists them (the force sensor goes with the slave).
# CONFIG's devices: section holds master:, then slave: and what follows it (force_sensor:); the
# role: line and the network: section are the caller's. Used by scenario 9 and by
# tests/integration/two_pc_cli.sh.
/^[^ #]/ { in_devices = ($0 ~ /^devices:/); skip = 0 }
in_devices && /^  master:/ { skip = (role == "slave") }
in_devices && /^  slave:/ { skip = (role == "master") }
!skip
