# Sourced by the CLI tests that drive one running teleopd over its control socket
# (reload_set_cli.sh, tare_cli.sh): their arguments, a scratch directory removed at exit with the
# daemon (the caller sets `pid`), the failure count, and `ctl` for teleopctl on that socket.
#   . running_daemon_lib.sh   (with TELEOPD TELEOPCTL SOURCE_DIR as the script's arguments)
teleopd=$1
teleopctl=$2
src=$3
work=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
failures=0
fail() { echo "FAIL $*"; failures=$((failures + 1)); }
sock=$work/teleopd.sock
ctl() { "$teleopctl" --socket "$sock" --timeout 3 "$@"; }
