# A stall of teleopd in a candump -L capture, for scenario 6. POSIX awk (busybox awk in the VM).
#
#   awk -v drives="1 2" [-v sigma_e=S -v n_per_mille=K] -f check-stall.awk CAPTURE
#
# The stall is the longest gap between teleopd's SYNCs (0x080, DLC 0) after operation began (the
# first RPDO1 with controlword 0x0F). Times in ms; "none" when it did not happen.
#   "STALL sync_gap <ms> <start, ms from the capture's first frame>"
#   per drive node n, with ref = the RPDO1 that began its longest gap between RPDO1s that overlaps
#   the SYNC gap (a stop between the SYNC and the RPDO1s of a cycle shifts the RPDO1s' gap a little
#   before the SYNCs' one; after a safe stop there may be no RPDO1 at all):
#   "STALL rpdo_gap <n> <ms from ref to its next RPDO1, or none after ref>"
#   "STALL emcy <n> <code> <ms after ref>"  its first EMCY after ref (or "STALL emcy <n> none")
#   "STALL motor <n> <TPDO2s after the EMCY> <largest |torque actual|> <TPDO1s with the fault bit>"
#   with sigma_e and n_per_mille (N or N·m per mille of the drives' rated torque):
#   "STALL books_bound_J <J>"  the books' noise bound (docs/design.md "The books' noise bound"):
#     5 sigma_e sqrt(sum of the squared torque steps of every drive's RPDO1s) + 20 sigma_e max|torque|
# No ^ or sqrt(): busybox awk may be built without math support.
function hex(s,    i, c, v) {
  v = 0; s = toupper(s)
  for (i = 1; i <= length(s); i++) { c = index("0123456789ABCDEF", substr(s, i, 1)); if (c == 0) return -1; v = v * 16 + c - 1 }
  return v
}
function byte(d, i) { return hex(substr(d, 2 * i + 1, 2)) }
function u16(d, i) { return byte(d, i) + 256 * byte(d, i + 1) }
function i16(d, i,    v) { v = u16(d, i); return v >= 32768 ? v - 65536 : v }
function root(x,    r, k) { if (x <= 0) return 0; r = x < 1 ? 1 : x; for (k = 0; k < 60; k++) r = (r + x / r) / 2; return r }
BEGIN {
  nd = split(drives, dl, " "); for (i = 1; i <= nd; i++) isdrive[dl[i] + 0] = 1
  op = -1
}
$1 == "DROPCOUNT:" { next }  # candump -d's report (check-candump.awk counts it)
{
  ts = $1; gsub(/[()]/, "", ts); split(ts, tp, ".")
  if (NR == 1) t0 = tp[1]
  t = (tp[1] - t0) + ("0." tp[2])
  split($3, f3, "#"); idt = f3[1]; d = f3[2]
  if (length(idt) != 3 || d ~ /^R/) next  # error frames, extended ids, remote frames
  n_lines++
  T[n_lines] = t; ID[n_lines] = hex(idt); D[n_lines] = d
  id = ID[n_lines]
  if (id == 128 && d == "") { nsync++; S[nsync] = t; if (op >= 0 && nsync > 1 && S[nsync - 1] >= op && t - S[nsync - 1] > gap) { gap = t - S[nsync - 1]; gap_start = S[nsync - 1]; gap_end = t } }
  n = id - 512
  if (n >= 1 && n <= 127 && isdrive[n] && length(d) == 8) {
    if (op < 0 && u16(d, 0) == 15) op = t
    tq = i16(d, 2) * n_per_mille
    if (n in last_tq) steps += (tq - last_tq[n]) * (tq - last_tq[n])
    last_tq[n] = tq
    atq = tq < 0 ? -tq : tq
    if (atq > max_tq) max_tq = atq
  }
}
END {
  if (gap == 0) { print "STALL sync_gap none"; exit }
  printf "STALL sync_gap %.1f %.1f\n", gap * 1000, gap_start * 1000
  for (i = 1; i <= nd; i++) {
    n = dl[i] + 0; ref = -1; next_rpdo = -1; te = -1; code = ""; m2 = 0; mx = 0; flt = 0; prev = -1; longest = -1
    for (k = 1; k <= n_lines; k++) {
      if (ID[k] != 512 + n || length(D[k]) != 8 || T[k] < op) continue
      if (prev >= 0 && prev < gap_end && T[k] > gap_start && T[k] - prev > longest) { longest = T[k] - prev; ref = prev; next_rpdo = T[k] }
      prev = T[k]
    }
    # None after the last one, which came before the SYNC gap ended: the gap runs to the end.
    if (prev >= 0 && prev < gap_end && T[n_lines] - prev > longest) { ref = prev; next_rpdo = -1 }
    for (k = 1; k <= n_lines; k++) {
      if (ref < 0 || T[k] <= ref) continue
      if (te < 0 && ID[k] == 128 + n && length(D[k]) == 16) { te = T[k]; code = sprintf("0x%04X", u16(D[k], 0)); continue }
      if (te >= 0 && ID[k] == 640 + n && length(D[k]) == 12) { m2++; v = i16(D[k], 4); if (v < 0) v = -v; if (v > mx) mx = v }
      if (te >= 0 && ID[k] == 384 + n && length(D[k]) >= 4) { if (int(u16(D[k], 0) / 8) % 2 == 1) flt++ }
    }
    if (next_rpdo < 0) printf "STALL rpdo_gap %d none\n", n
    else printf "STALL rpdo_gap %d %.1f\n", n, (next_rpdo - ref) * 1000
    if (te < 0) printf "STALL emcy %d none\n", n
    else printf "STALL emcy %d %s %.1f\n", n, code, (te - ref) * 1000
    printf "STALL motor %d %d %d %d\n", n, m2, mx, flt
  }
  if (sigma_e != "") printf "STALL books_bound_J %.6f\n", 5 * sigma_e * root(steps) + 20 * sigma_e * max_tq
}
