"""The simulated world behind the fake rig: a participant, lap motion, a camera scene."""
