# shellcheck shell=bash
# Host-side helpers of the vcan tier (sourced by run and build-initramfs; bash).

VCAN_TIER_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
VCAN_REPO_ROOT=$(cd "$VCAN_TIER_DIR/../.." && pwd)

# The binaries the scenarios use, by name, and where CMake puts them in a build dir.
VCAN_PROJECT_BINARIES=(teleopd teleop-vcan-sim test_drivers)
# can-utils the scenarios use (cangen: optional load generator).
VCAN_CAN_UTILS=(candump cansend canplayer cangen)
# The kernel modules, in insmod order (vcan needs can-dev; can-raw needs can; veth and sch_netem,
# for scenario 9's two network namespaces with delay and loss, need nothing).
VCAN_MODULES=(net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan drivers/net/veth
  net/sched/sch_netem)
# iproute2's ip (the documented syntax, `ip link add dev X type vcan`; busybox's applet otherwise)
# and tc (netem), where the host has them.
VCAN_NET_TOOLS=(ip tc)

vlog() { printf 'vcan: %s\n' "$*" >&2; }
vdie() { printf 'vcan: error: %s\n' "$*" >&2; exit 2; }

# find_project_binary BUILD NAME: the newest executable called NAME under BUILD (or nothing).
find_project_binary() {
  local build=$1 name=$2
  find -L "$build" -type f -name "$name" -perm -u+x -not -path '*/CMakeFiles/*' -printf '%T@ %p\n' \
    2>/dev/null | sort -rn | head -n1 | cut -d' ' -f2-
}

# host_has_vcan: true when this kernel can create a vcan interface (loads the module if needed).
host_has_vcan() {
  [ "$(id -u)" -eq 0 ] || { ip link show type vcan 2>/dev/null | grep -q . && return 0; return 1; }
  modprobe vcan 2>/dev/null || true
  modprobe can-raw 2>/dev/null || true
  local probe="vcanprobe$$"
  probe=${probe:0:15}
  if ip link add dev "$probe" type vcan 2>/dev/null; then
    ip link del dev "$probe" 2>/dev/null || true
    # A CAN_RAW socket must work too (can-raw loaded): the scenarios need it.
    [ -d /proc/net/can ] || return 1
    return 0
  fi
  return 1
}

# copy_with_libs SRC DEST_ROOT DEST_PATH: copies an executable and every shared library ldd lists
# for it (at the same absolute paths) into DEST_ROOT, plus the dynamic loader.
copy_with_libs() {
  local src=$1 root=$2 dest=$3 lib
  install -D -m 0755 "$src" "$root$dest"
  if ! ldd "$src" >/dev/null 2>&1; then return 0; fi  # static
  while read -r lib; do
    [ -n "$lib" ] || continue
    [ -e "$root$lib" ] && continue
    install -D -m 0755 "$(readlink -f "$lib")" "$root$lib"
  done < <(ldd "$src" | awk '/=> \//{print $3} /^[[:space:]]*\/[^ ]*ld-linux/{print $1}')
}
