"""The topics of a session log (DESIGN.md 5)."""

CAMERA = "/camera/image"
IMU = "/imu"
MOTOR = "/motor/body"
BELT = "/belt/force"
CUE = "/protocol/cue"
TRACKING = "/clock/tracking"
EVENT = "/session/event"
