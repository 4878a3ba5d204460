devices: {}
