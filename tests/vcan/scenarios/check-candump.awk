# Checks a candump -L capture of a whole teleopd run (start-up, operation, clean stop) against
# the configuration's expectations (configs/<name>.expect). POSIX awk (busybox awk in the VM).
#
#   awk -v sync_rate_min=0.5 -v tpdo_miss_max=0 -f check-candump.awk EXPECT CAPTURE
#
# Prints "CHECK <what> PASS|FAIL <detail>" per check and "CHECK-END <number of failures>".
# Checks (docs/design.md "CAN profile"):
#   sync/<if>        SYNC (0x080, DLC 0) on every bus, mean rate >= sync_rate_min x rate_hz
#   heartbeat/<if>   teleopd's heartbeat (0x700 + master_node, operational) on every bus
#   tpdo/<node>      in operation, every SYNC answered by TPDO1 and TPDO2 (sensors: TPDO1): as
#                    no SYNC without its answers (two at the window's edges aside). How many came only
#                    after the next SYNC is reported, and fails only above tpdo_miss_max when that
#                    is set: under TCG the emulator process is not real-time, so late is not lost.
#   torque/<node>    every RPDO1 has DLC 4 and |target torque| <= the torque limit
#   startup/<node>   NMT reset communication -> boot-up -> SDO 0x6060=10 (CST), 0x1017, 0x1016:01,
#                    0x1400:05 = drive_deadline_ms when the expect file has it (RPDO1 deadline)
#                    (each answered, none aborted) -> NMT start -> controlword 0x06 -> 0x07 -> 0x0F
#                    -> statusword operation enabled
#   stop/<node>      after operation: controlword 0x07 -> 0x06 -> NMT stop, zero torque
function hex(s,    i, c, v) {
  v = 0
  s = toupper(s)
  for (i = 1; i <= length(s); i++) {
    c = index("0123456789ABCDEF", substr(s, i, 1))
    if (c == 0) return -1
    v = v * 16 + c - 1
  }
  return v
}
function byte(data, i) { return hex(substr(data, 2 * i + 1, 2)) }
function u16(data, i) { return byte(data, i) + 256 * byte(data, i + 1) }
function i16(data, i,    v) { v = u16(data, i); return v >= 32768 ? v - 65536 : v }
function check(what, ok, detail) {
  printf "CHECK %s %s %s\n", what, ok ? "PASS" : "FAIL", detail
  if (!ok) failures++
}
function ms(t) { return sprintf("%.1f ms", t * 1000) }

FNR == NR {  # the expectations
  if ($0 ~ /^#/ || NF == 0) next
  if ($1 == "rate_hz") rate_hz = $2
  else if ($1 == "master_node") master_node = $2
  else if ($1 == "master_heartbeat_ms") master_hb_ms = $2
  else if ($1 == "drive_deadline_ms") deadline_ms = $2  # written to each drive's 0x1400:05
  else if ($1 ~ /_(ms|cycles)$/) next  # timeouts: for the fault scenarios
  else {
    ifaces[++n_ifaces] = $1
    for (f = 2; f <= NF; f++) {
      split($f, kv, "=")
      m = split(kv[2], items, ",")
      for (k = 1; k <= m; k++) {
        if (items[k] == "") continue
        split(items[k], nl, ":")
        node = nl[1] + 0
        if (kv[1] == "drives") { drives[++n_drives] = node; limit[node] = nl[2] + 0 }
        else { sensors[++n_sensors] = node }
        iface_of[node] = $1
      }
    }
  }
  next
}

$1 == "DROPCOUNT:" { capture_drops += $3; next }  # candump -d: frames its socket dropped

{  # "(sec.usec) iface ID#DATA"
  ts = $1; gsub(/[()]/, "", ts)
  split(ts, tp, ".")
  if (!have_t0) { t0 = tp[1]; have_t0 = 1 }
  t = (tp[1] - t0) + ("0." tp[2])
  ifc = $2
  split($3, f3, "#")
  idtxt = f3[1]; data = f3[2]
  if (data ~ /^R/) next  # remote request
  id = hex(idtxt)
  if (length(idtxt) == 8 && id >= 536870912) { error_frames++; next }
  if (length(idtxt) == 8) next  # 29-bit: not ours
  len = length(data) / 2
  lines++

  if (id == 128 && len == 0) {  # SYNC
    nsync[ifc]++
    sync_t[ifc, nsync[ifc]] = t
    if (nsync[ifc] == 1) first_sync[ifc] = t
    last_sync[ifc] = t
    next
  }
  if (id == 0 && len == 2) {  # NMT
    cmd = byte(data, 0); target = byte(data, 1)
    for (d = 1; d <= n_drives; d++) {
      node = drives[d]
      if (iface_of[node] != ifc || (target != 0 && target != node)) continue
      if (cmd == 130 && !(node in t_reset)) t_reset[node] = t
      if (cmd == 1 && (node in t_sdo_done) && !(node in t_start)) t_start[node] = t
      if (cmd == 2 && (node in t_last_enable)) t_nmt_stop[node] = t
    }
    next
  }
  node = id % 128; base = id - node
  if (iface_of[node] != ifc && !(base == 1792 && node == master_node % 128)) next
  if (base == 1792) {  # heartbeat
    if (node == master_node) { hb[ifc]++; if (byte(data, 0) != 5) hb_bad[ifc]++; next }
    if (byte(data, 0) == 0 && (node in t_reset) && !(node in t_boot)) t_boot[node] = t
    next
  }
  if (base == 1536 && len == 8) {  # SDO request
    sdo_cmd = byte(data, 0); key = u16(data, 1) * 256 + byte(data, 3)
    pending[node, key] = 1
    if ((node in t_boot) && key == 24672 * 256 + 0 && byte(data, 4) == 10) sdo_cst[node] = t
    if (key == 4119 * 256) sdo_1017[node] = t
    if (key == 4118 * 256 + 1) sdo_1016[node] = t
    if (key == 5120 * 256 + 5) { sdo_1400[node] = t; sdo_1400_value[node] = u16(data, 4) }
    next
  }
  if (base == 1408 && len == 8) {  # SDO response
    key = u16(data, 1) * 256 + byte(data, 3)
    if (byte(data, 0) == 128) {
      aborts[node] = aborts[node] sprintf(" 0x%04X:%02d abort 0x%02X%02X%02X%02X", int(key / 256), key % 256,
        byte(data, 7), byte(data, 6), byte(data, 5), byte(data, 4))
    } else if ((node, key) in pending) {
      delete pending[node, key]
      answered[node]++
      if ((node in sdo_cst) && (node in sdo_1017) && (node in sdo_1016) && (deadline_ms == "" || (node in sdo_1400))) t_sdo_done[node] = t
    }
    next
  }
  if (base == 512) {  # RPDO1: controlword, target torque
    rpdos[node]++
    if (len != 4) { bad_len[node]++; next }
    cw = u16(data, 0); tq = i16(data, 2); atq = tq < 0 ? -tq : tq
    if (atq > max_tq[node]) max_tq[node] = atq
    if (atq > limit[node]) over[node]++
    if (cw == 6 && !(node in t_cw6)) t_cw6[node] = t
    if (cw == 7 && (node in t_cw6) && !(node in t_cw7)) t_cw7[node] = t
    if (cw == 15 && (node in t_cw7) && !(node in t_cw15)) t_cw15[node] = t
    if (cw == 15) { t_last_enable[node] = t; delete t_stop7[node]; delete t_stop6[node]; delete t_nmt_stop[node]; stop_torque[node] = 0 }
    if ((node in t_last_enable) && cw != 15) {
      if (cw == 7 && !(node in t_stop7)) t_stop7[node] = t
      if (cw == 6 && (node in t_stop7) && !(node in t_stop6)) t_stop6[node] = t
      if (atq > stop_torque[node]) stop_torque[node] = atq
    }
    next
  }
  if (base == 384) {  # TPDO1
    tpdo1[node]++
    tpdo1_t[node, tpdo1[node]] = t
    if (len == 6 && (node in t_cw15) && !(node in t_enabled)) {
      sw = u16(data, 0)
      # statusword & 0x6F == 0x27 (awk has no bit operators: take the bits one by one)
      b = 0; v = sw; pw = 1
      for (bit = 0; bit < 7; bit++) { if (v % 2 == 1 && bit != 4) b += pw; v = int(v / 2); pw *= 2 }
      if (b == 39) t_enabled[node] = t
    }
    next
  }
  if (base == 640) { tpdo2[node]++; tpdo2_t[node, tpdo2[node]] = t; next }
}

# answered(node, kind, from, to): SYNCs on the node's bus in [from, to) not followed by the TPDO
# before the next SYNC.
function misses(node, kind, from, to,    ifc, s, j, n, ts, te, count, found, total) {
  ifc = iface_of[node]; count = 0; total = 0; j = 1
  n = kind == 1 ? tpdo1[node] : tpdo2[node]
  for (s = 1; s < nsync[ifc]; s++) {
    ts = sync_t[ifc, s]; te = sync_t[ifc, s + 1]
    if (ts < from || te > to) continue
    total++
    found = 0
    while (j <= n && (kind == 1 ? tpdo1_t[node, j] : tpdo2_t[node, j]) < ts) j++
    if (j <= n && (kind == 1 ? tpdo1_t[node, j] : tpdo2_t[node, j]) < te) found = 1
    if (!found) count++
  }
  checked_syncs = total
  return count
}

# answers(node, kind, from, to): TPDOs of the node in [from, to + 50 ms).
function answers(node, kind, from, to,    j, n, t0, count) {
  n = kind == 1 ? tpdo1[node] : tpdo2[node]; count = 0
  for (j = 1; j <= n; j++) {
    t0 = kind == 1 ? tpdo1_t[node, j] : tpdo2_t[node, j]
    if (t0 >= from && t0 < to + 0.05) count++
  }
  return count
}
# No SYNC unanswered (the window edges aside); the 50 ms tail may hold a few answers to later SYNCs.
function answered_all(syncs, got) { return syncs > 0 && got >= syncs - 2 && got <= syncs + 100 }

END {
  failures = 0
  if (rate_hz == "") { print "CHECK expectations FAIL no rate_hz in the expect file"; print "CHECK-END 1"; exit 1 }
  # A frame candump's socket dropped is missing from every check below: say so first, as its own
  # failure, so that a MISSING further down is not read as teleopd's.
  check("capture", capture_drops == 0, capture_drops == 0 ? "candump dropped no frame" : \
        sprintf("candump dropped %d frames (receive buffer full): the capture is incomplete", capture_drops))
  if (sync_rate_min == "") sync_rate_min = 0.5
  if (tpdo_miss_max == "") tpdo_miss_max = -1
  printf "capture: %d frames (%d error frames) over %.2f s\n", lines, error_frames, t
  for (i = 1; i <= n_ifaces; i++) {
    ifc = ifaces[i]
    span = last_sync[ifc] - first_sync[ifc]
    rate = span > 0 ? (nsync[ifc] - 1) / span : 0
    maxgap = 0
    for (s = 2; s <= nsync[ifc]; s++) if (sync_t[ifc, s] - sync_t[ifc, s - 1] > maxgap) maxgap = sync_t[ifc, s] - sync_t[ifc, s - 1]
    check("sync/" ifc, nsync[ifc] > 1 && rate >= sync_rate_min * rate_hz && rate <= 1.1 * rate_hz,
      sprintf("%d SYNCs, %.0f Hz (configured %d, at least %.0f), longest gap %s", nsync[ifc], rate, rate_hz, sync_rate_min * rate_hz, ms(maxgap)))
    want = span / (master_hb_ms / 1000.0) * 0.5
    check("heartbeat/" ifc, hb[ifc] >= want && hb[ifc] > 0 && hb_bad[ifc] == 0,
      sprintf("%d heartbeats of node %d (expected about %.0f), %d not operational", hb[ifc], master_node, span / (master_hb_ms / 1000.0), hb_bad[ifc] + 0))
  }
  for (d = 1; d <= n_drives; d++) {
    node = drives[d]
    ok = (node in t_reset) && (node in t_boot) && (node in t_sdo_done) && (node in t_start) && (node in t_cw6) && (node in t_cw7) && (node in t_cw15) && (node in t_enabled) && aborts[node] == ""
    if (deadline_ms != "") ok = ok && (node in sdo_1400) && sdo_1400_value[node] == deadline_ms + 0
    detail = sprintf("reset %s, boot-up %s, SDO done %s (%d answered%s%s), NMT start %s, cw 0x06 %s, 0x07 %s, 0x0F %s, operation enabled %s",
      (node in t_reset) ? ms(t_reset[node]) : "MISSING", (node in t_boot) ? ms(t_boot[node]) : "MISSING",
      (node in t_sdo_done) ? ms(t_sdo_done[node]) : "MISSING", answered[node], aborts[node] == "" ? "" : ";" aborts[node],
      deadline_ms == "" ? "" : ((node in sdo_1400) ? sprintf("; 0x1400:05 = %d ms, expected %d", sdo_1400_value[node], deadline_ms) : "; 0x1400:05 MISSING"),
      (node in t_start) ? ms(t_start[node]) : "MISSING", (node in t_cw6) ? ms(t_cw6[node]) : "MISSING",
      (node in t_cw7) ? ms(t_cw7[node]) : "MISSING", (node in t_cw15) ? ms(t_cw15[node]) : "MISSING",
      (node in t_enabled) ? ms(t_enabled[node]) : "MISSING")
    check("startup/" node, ok, detail)
    check("torque/" node, rpdos[node] > 0 && over[node] == 0 && bad_len[node] == 0,
      sprintf("%d RPDO1s, largest |torque| %d per mille (limit %d), %d over the limit, %d with DLC != 4", rpdos[node], max_tq[node], limit[node], over[node], bad_len[node]))
    if ((node in t_enabled) && (node in t_last_enable)) {
      m1 = misses(node, 1, t_enabled[node], t_last_enable[node]); n1 = checked_syncs
      m2 = misses(node, 2, t_enabled[node], t_last_enable[node])
      a1 = answers(node, 1, t_enabled[node], t_last_enable[node]); a2 = answers(node, 2, t_enabled[node], t_last_enable[node])
      check("tpdo/" node, answered_all(n1, a1) && answered_all(n1, a2) && (tpdo_miss_max < 0 || (m1 <= tpdo_miss_max && m2 <= tpdo_miss_max)),
        sprintf("%d SYNCs in operation, %d TPDO1 and %d TPDO2 answers; %d and %d came after the next SYNC", n1, a1, a2, m1, m2))
    } else check("tpdo/" node, 0, "never in operation")
    check("stop/" node, (node in t_stop7) && (node in t_stop6) && (node in t_nmt_stop) && t_nmt_stop[node] >= t_stop6[node] && stop_torque[node] == 0,
      sprintf("after the last 0x0F (%s): cw 0x07 %s, 0x06 %s, NMT stop %s, largest |torque| %d",
        (node in t_last_enable) ? ms(t_last_enable[node]) : "never", (node in t_stop7) ? ms(t_stop7[node]) : "MISSING",
        (node in t_stop6) ? ms(t_stop6[node]) : "MISSING", (node in t_nmt_stop) ? ms(t_nmt_stop[node]) : "MISSING", stop_torque[node]))
  }
  for (k = 1; k <= n_sensors; k++) {
    node = sensors[k]
    # the sensor answers SYNC while any drive is in operation
    from = -1; to = -1
    for (d = 1; d <= n_drives; d++) if ((drives[d] in t_enabled) && (from < 0 || t_enabled[drives[d]] > from)) from = t_enabled[drives[d]]
    for (d = 1; d <= n_drives; d++) if ((drives[d] in t_last_enable) && (to < 0 || t_last_enable[drives[d]] < to)) to = t_last_enable[drives[d]]
    if (from >= 0 && to > from) {
      m1 = misses(node, 1, from, to); a1 = answers(node, 1, from, to)
      check("tpdo/" node, answered_all(checked_syncs, a1) && (tpdo_miss_max < 0 || m1 <= tpdo_miss_max),
        sprintf("force sensor: %d SYNCs, %d TPDO answers, %d after the next SYNC", checked_syncs, a1, m1))
    } else check("tpdo/" node, 0, "force sensor: no operation window")
  }
  printf "CHECK-END %d\n", failures
  exit failures > 0
}
