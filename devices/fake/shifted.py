"""A fake device whose stamps are off by a known amount: the misalignment (a camera time mapped
wrongly from its sensor clock, a belt start guessed late) that the release's alignment check
must find from the content (`[fake] shift_ms`, docs/fake-rig.md)."""

from __future__ import annotations

import threading
from dataclasses import replace

from devices.base import DeviceInfo, Sample, SensorDevice


class Shifted:
    def __init__(self, device: SensorDevice, shift_ns: int) -> None:
        self.device, self.shift_ns = device, shift_ns
        self.name, self.nominal_rate_hz = device.name, device.nominal_rate_hz
        self.notices = device.notices

    def __getattr__(self, name: str):  # anything else the fake offers, as it is
        return getattr(self.device, name)

    def open(self) -> DeviceInfo:
        return self.device.open()

    def read(self, stop: threading.Event) -> Sample | None:
        sample = self.device.read(stop)
        return None if sample is None else replace(sample, taken_ns=sample.taken_ns + self.shift_ns)

    def close(self) -> None:
        self.device.close()
