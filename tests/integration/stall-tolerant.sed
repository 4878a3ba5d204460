# sed -f stall-tolerant.sed CONFIG: the drives' monitors and the missed-feedback limit of a config
# made to outlast this shared host's stalls (20 ms and more happen, 90 ms under ctest -j2), for the
# real-time tests that check something else (instance locks, the link's supervision): there, a
# drive's SYNC monitor or RPDO deadline must not take the stop first. The stall tests keep theirs.
s/^\(  drive_deadline_ms:\) .*/\1 100/
s/^\(  sync_timeout_ms:\) .*/\1 250/
s/^\(  max_missed_cycles:\) .*/\1 50/
