# Reaction times in a candump -L capture, for the fault scenarios (2 and 3). POSIX awk.
#
#   awk -v mode=MODE -v drives="1 2" -v sensors="10" -v master=127 -f check-fault.awk CAPTURE
#
# mode=device-lost   reference: the last frame of any emulated node (TPDO, heartbeat, EMCY, SDO)
# mode=error-frame   reference: the first error frame (e.g. the injected bus-off)
#   then teleopd's reaction in the RPDO1s after the reference:
#   "FAULT zero_ms X"     from the reference to the first RPDO1 after which every torque is 0
#   "FAULT disable_ms X"  from the reference to the first controlword other than 0x0F
#   "FAULT rpdos_after N" RPDO1s after the reference (per drive, summed)
# mode=master-lost   reference: teleopd's last heartbeat (0x700 + master); per drive node n:
#   "FAULT emcy <n> <ms after the reference> <code>"  first EMCY of n after the reference, or
#   "FAULT emcy <n> none"
#   "FAULT motor <n> <TPDO2s after the EMCY> <largest |torque actual|> <TPDO1s with fault bit>"
#   "FAULT emcycode <n> <code> <ms after the reference>"  the first EMCY of each code of n after it
# Times in ms; "none" when it did not happen.
function hex(s,    i, c, v) {
  v = 0; s = toupper(s)
  for (i = 1; i <= length(s); i++) { c = index("0123456789ABCDEF", substr(s, i, 1)); if (c == 0) return -1; v = v * 16 + c - 1 }
  return v
}
function byte(d, i) { return hex(substr(d, 2 * i + 1, 2)) }
function u16(d, i) { return byte(d, i) + 256 * byte(d, i + 1) }
function i16(d, i,    v) { v = u16(d, i); return v >= 32768 ? v - 65536 : v }
BEGIN {
  nd = split(drives, dl, " "); for (i = 1; i <= nd; i++) isdrive[dl[i] + 0] = 1
  ns = split(sensors, sl, " "); for (i = 1; i <= ns; i++) issensor[sl[i] + 0] = 1
  master += 0
}
$1 == "DROPCOUNT:" { next }  # candump -d's report (check-candump.awk counts it)
{
  ts = $1; gsub(/[()]/, "", ts); split(ts, tp, ".")
  if (NR == 1) t0 = tp[1]
  t = (tp[1] - t0) + ("0." tp[2])
  split($3, f3, "#"); idt = f3[1]; d = f3[2]
  n_lines++
  T[n_lines] = t; ID[n_lines] = idt; D[n_lines] = d
  id = hex(idt)
  if (length(idt) == 8 && id >= 536870912) { if (!have_err) { t_err = t; have_err = 1 } ; next }
  if (length(idt) == 8 || d ~ /^R/) next
  node = id % 128; base = id - node
  if ((isdrive[node] || issensor[node]) && node > 0 && (base == 384 || base == 640 || base == 1792 || base == 128 || base == 1408)) t_dev = t
  if (node == master && base == 1792) t_master = t
}
END {
  if (mode == "error-frame") { if (!have_err) { print "FAULT reference none"; exit } ref = t_err }
  else if (mode == "device-lost") ref = t_dev
  else ref = t_master
  printf "FAULT reference_ms %.1f\n", ref * 1000
  if (mode == "master-lost") {
    for (i = 1; i <= nd; i++) {
      n = dl[i] + 0; te = -1
      for (k = 1; k <= n_lines; k++) {
        if (T[k] <= ref || length(ID[k]) != 3) continue
        id = hex(ID[k])
        if (id == 128 + n && length(D[k]) == 16) {
          c = sprintf("0x%04X", u16(D[k], 0))
          if (!((n, c) in first_of)) { first_of[n, c] = T[k]; printf "FAULT emcycode %d %s %.1f\n", n, c, (T[k] - ref) * 1000 }
        }
        if (te < 0 && id == 128 + n && length(D[k]) == 16) { te = T[k]; code = sprintf("0x%04X", u16(D[k], 0)); continue }
        if (te >= 0 && id == 640 + n && length(D[k]) == 12) { m2++; v = i16(D[k], 4); if (v < 0) v = -v; if (v > mx) mx = v }
        if (te >= 0 && id == 384 + n && length(D[k]) >= 4) { sw = u16(D[k], 0); if (int(sw / 8) % 2 == 1) flt++ }
      }
      if (te < 0) printf "FAULT emcy %d none\n", n
      else printf "FAULT emcy %d %.1f %s\n", n, (te - ref) * 1000, code
      printf "FAULT motor %d %d %d %d\n", n, m2 + 0, mx + 0, flt + 0
      m2 = 0; mx = 0; flt = 0
    }
    exit
  }
  last_nonzero = -1; first_after = -1; disable = -1; count = 0
  for (k = 1; k <= n_lines; k++) {
    if (T[k] <= ref || length(ID[k]) != 3) continue
    id = hex(ID[k]); n = id - 512
    if (n < 1 || n > 127 || !isdrive[n] || length(D[k]) != 8) continue
    count++
    if (first_after < 0) first_after = k
    if (i16(D[k], 2) != 0) last_nonzero = k
    if (disable < 0 && u16(D[k], 0) != 15) disable = T[k]
  }
  zero = -1
  if (first_after >= 0) {
    if (last_nonzero < 0) zero = T[first_after]
    else for (k = last_nonzero + 1; k <= n_lines; k++) if (length(ID[k]) == 3 && hex(ID[k]) - 512 >= 1 && isdrive[hex(ID[k]) - 512]) { zero = T[k]; break }
  }
  if (zero < 0) print "FAULT zero_ms none"; else printf "FAULT zero_ms %.1f\n", (zero - ref) * 1000
  if (disable < 0) print "FAULT disable_ms none"; else printf "FAULT disable_ms %.1f\n", (disable - ref) * 1000
  printf "FAULT rpdos_after %d\n", count
}
