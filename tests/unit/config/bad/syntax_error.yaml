# an unclosed flow sequence
buses: [{name: sim0, interface: sim}
rate_hz: 1000
