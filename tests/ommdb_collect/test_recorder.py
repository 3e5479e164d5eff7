"""The recorder keeps devices running when the disk is slow, and counts what it drops."""

import threading

from devices.base import DeviceInfo, Sample
from devices.belt import BeltReading
from devices.clock import ScaledClock
from devices.pacing import Ticker
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.recorder import Recorder


class FastBelt:
    name = "belt"
    nominal_rate_hz = 200.0

    def __init__(self, clock):
        self.clock = clock
        self.ticker = Ticker(clock, self.nominal_rate_hz)

    def open(self):
        return DeviceInfo("test", "0")

    def read(self, stop):
        tick = self.ticker.wait(stop)
        return (
            None
            if tick is None
            else Sample(self.clock.realtime_ns(), BeltReading(float(tick.index)))
        )

    def close(self):
        pass


class SlowDisk(SessionLogWriter):
    """Every write of a belt sample takes a while, as on a stalled SD card."""

    def __init__(self, stream, gate: threading.Event):
        super().__init__(stream)
        self.gate = gate

    def write(self, topic, *args):
        if topic == "/belt/force":
            self.gate.wait(0.02)
        super().write(topic, *args)


def test_a_slow_writer_drops_counted_samples_never_blocks_the_device(tmp_path):
    clock = ScaledClock(speed=1)
    path = tmp_path / "slow.mcap"
    gate = threading.Event()
    with path.open("wb") as f:
        log = SlowDisk(f, gate)
        device = FastBelt(clock)
        recorder = Recorder(clock, log, [device], queue_size=8)
        recorder.start()
        stop = threading.Event()
        stop.wait(1.0)
        recorder.stop()
        log.finish()
    stats = recorder.stats["belt"]
    assert stats.dropped > 50  # 200 Hz in, about 50 Hz out
    assert stats.received >= 40
    assert device.ticker._next >= 190  # the device kept its rate
    with SessionLog(path) as read_back:
        belt = list(read_back.messages(["/belt/force"]))
        events = [m.data for m in read_back.messages(["/session/event"])]
    sequences = [m.sequence for m in belt]
    assert len(belt) == stats.received
    missing = set(range(stats.received + stats.dropped)) - set(sequences)
    assert len(missing) == stats.dropped  # every drop is a gap in the sequence
    # the value carries the device's own index: what was written is exactly the kept samples
    assert [int(m.data["force_n"]) for m in belt] == sequences
    reported = sum(e["fields"]["dropped"] for e in events if e["kind"] == "drop")
    assert reported == stats.dropped
