# a list used as a key
buses: [{name: sim0, interface: sim}]
? [a, b]
: 1
