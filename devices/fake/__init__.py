"""The fake twins of the drivers: simulated devices on an injected clock, for the fake rig."""
