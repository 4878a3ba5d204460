rate_hz: 1000
  joints: 1
