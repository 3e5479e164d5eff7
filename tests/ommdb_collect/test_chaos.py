"""The chaos session (`rigs/fake-chaos.toml`): the real drivers on the vendor fakes, every
vendor-library failure brought on once at a time drawn from the session id. The session
finishes, the log is finished, every outage is an event and in the verdict, no traceback,
and no more samples are lost than the outages took. Logs are read back with the plain mcap
reader."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ommdb_collect.failures import KINDS, Failure
from ommdb_collect.log import topics
from tests.conftest import REPO_RIGS, collect
from tests.ommdb_collect.mcap_read import events, read_raw

RATES = {"camera": 30.0, "imu": 24.0, "motor": 21.0, "belt": 20.0}
TOPICS = {"camera": topics.CAMERA, "imu": topics.IMU, "motor": topics.MOTOR, "belt": topics.BELT}
# samples a stream may lose around each outage, beyond its length: a reconnect's re-anchoring
PER_OUTAGE = 3
# samples in one period: 2 across a chrony step back; a driver that made up the polls an
# outage missed would put a second's worth there (20-24). At 10x the host's hiccups, ten
# times longer in session time, crowd a few more together.
BURST = 3
BURST_AT_10X = 6
# The belt is left out of that at 10x: its stamps come from its packets' arrivals, which at
# 10x carry ten times the host's scheduling jitter. A reader woken 1-3 ms late (host) then
# looks like a packet a period late, the driver counts a loss that was not, and the samples
# after it are stamped a period or more early, onto the ones before. In simulated time the
# belt is held to the same bound as the others (docs/reliability.md, "seen and left").


def most_in_one_period(stamps: list[int], rate: float) -> int:
    t = np.sort(np.array(stamps, dtype=np.int64))
    return int((np.searchsorted(t, t + round(1e9 / rate), side="left") - np.arange(len(t))).max())


def chaos_session(tmp_path, participant: str, speed: str):
    data = tmp_path / "data"
    done = collect(
        "run",
        *("--rig", str(REPO_RIGS / "fake-chaos.toml"), "--speed", speed, "--yes"),
        *("--condition", "breathing-lap", "--cadence", "4444", "--participant", participant),
        *("--data", str(data)),
    )
    path = data / "raw" / participant / f"{participant}_breathing-lap_4444.mcap"
    return done, path


def check_chaos_session(done, path, host_share: float = 0.0, burst: int = BURST) -> None:
    """`host_share`: of each stream's samples, how many the host's own hiccups may cost on
    a clock scaled from the host's (at 10x, a 5 ms hiccup is a missed IMU poll); 0 in
    simulated time."""
    output = done.stdout + done.stderr
    assert "Traceback" not in output and done.returncode == 0, output[-3000:]
    by_topic, metadata, summary = read_raw(path)  # the index and summary: a finished log
    assert summary is not None and summary.statistics.message_count > 0
    meta = metadata[-1]  # the end record
    assert meta["completed"] == "true"
    failures = [Failure(**f) for f in json.loads(meta["rig_profile"])["failures"]]
    assert {f.kind for f in failures} == set(KINDS)  # every kind, once
    logged = events(by_topic["/session/event"])
    assert not [e for e in logged if e["kind"] == "error"]
    verdict = json.loads(meta["verdict"])
    stalls = [e for e in logged if e["kind"] == "stall"]
    outages = verdict["outages"]
    assert len(outages) == len(stalls)  # every stall, however short, named in the verdict
    for e in stalls:
        device, duration = e["fields"]["device"], e["fields"]["duration_s"]
        assert any(o.startswith(f"{device} {duration:.2f} s at ") for o in outages)
    assert_each_failure_shows(failures, logged)
    assert "hardware error (overload)" in done.stdout  # the fault is a reason, by name
    assert_losses_within_outages(by_topic, logged, failures, host_share, burst)


def assert_each_failure_shows(failures: list[Failure], logged: list[dict]) -> None:
    """A failure that takes samples shows as a dropout or stall of its device; one the
    drivers absorb (a retried packet, a flipped bit) as its retry, corrupt or implausible."""
    kinds_of = {e["kind"] for e in logged}
    by_device = {
        d: {e["kind"] for e in logged if e["fields"].get("device") == d}
        for d in ("belt", "motor", "imu")
    }
    assert {"dropout", "stall", "reconnect"} <= by_device["belt"]  # the unplug
    assert {"dropout", "stall", "reconnect"} <= by_device["motor"]  # the U2D2 out
    assert {"dropout", "stall"} <= by_device["imu"]  # the bus failing
    assert "fault" in by_device["motor"] and "implausible" in by_device["imu"]
    assert "retry" in kinds_of


def assert_losses_within_outages(
    by_topic, logged, failures: list[Failure], host_share: float, burst: int
) -> None:
    """Per stream: no sequence gap (the recorder dropped nothing), and the samples missing
    from the recording window are at most what its stalls, and the belt's counted losses,
    took; a chrony step adds its length to every stream."""
    step_s = sum(abs(f.step_s) for f in failures)
    times = {name: [row[2] for row in by_topic[topic]] for name, topic in TOPICS.items()}  # taken
    start = max(t[0] for t in times.values())
    end = min(t[-1] for t in times.values())
    for name, topic in TOPICS.items():
        sequences = [row[0] for row in by_topic[topic]]
        assert sequences == list(range(sequences[0], sequences[0] + len(sequences))), name
        rate = RATES[name]
        inside = [t for t in times[name] if start <= t <= end]
        lost = (end - start) / 1e9 * rate - len(inside)
        stalls = [
            e["fields"]["duration_s"]
            for e in logged
            if e["kind"] == "stall" and e["fields"]["device"] == name
        ]
        counted = sum(
            e["fields"].get("lost", 0)
            for e in logged
            if e["kind"] == "missing" and e["fields"].get("device") == name
        )
        allowed = (sum(stalls) + step_s) * rate + counted + PER_OUTAGE * (len(stalls) + 1)
        allowed += host_share * (end - start) / 1e9 * rate
        assert lost <= allowed, (name, lost, allowed, stalls)
        if name != "belt" or not host_share:  # see below
            assert most_in_one_period(times[name], rate) <= burst, name


def test_a_chaos_session_in_simulated_time_finishes_with_every_outage_named(tmp_path):
    check_chaos_session(*chaos_session(tmp_path, "101", "sim"))


# One line of seeds, for CI's `--dist loadgroup` (.ci/run): one 10x session at a time, beside
# the real-speed kills. Two at a time lost 263-359 camera frames on a host 3.6x slower than
# round 33's, and failed the same way here on one core shared with a busy loop, where one at
# a time passed (docs/decisions.md, round 33).
SEEDS_AT_10X = [
    pytest.param(seed, marks=pytest.mark.xdist_group("chaos-at-10x"))
    for seed in ("201", "202", "203", "204", "205")
]


@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.parametrize("participant", SEEDS_AT_10X)
def test_chaos_sessions_at_10x_over_5_seeds(tmp_path, participant):
    done, path = chaos_session(tmp_path, participant, "10")
    check_chaos_session(done, path, host_share=0.02, burst=BURST_AT_10X)


def test_listed_failures_come_at_their_session_times_and_nothing_else(tmp_path):
    profile = tmp_path / "two-failures.toml"
    profile.write_text(
        'name = "two-failures"\n[fake]\nfailures = [\n'
        '  { kind = "motor-unplug", at_s = 15, for_s = 2 },\n'
        '  { kind = "belt-lose", at_s = 20, for_s = 1 },\n]\n'
    )
    data = tmp_path / "data"
    done = collect(
        *("run", "--rig", str(profile), "--speed", "sim", "--yes", "--duration", "30"),
        *("--condition", "breathing-table", "--cadence", "4444", "--participant", "101"),
        *("--data", str(data)),
    )
    assert done.returncode == 0, done.stderr
    path = data / "raw" / "101" / "101_breathing-table_4444.mcap"
    by_topic, metadata, _ = read_raw(path)
    failures = json.loads(metadata[-1]["rig_profile"])["failures"]
    assert [f["kind"] for f in failures] == ["motor-unplug", "belt-lose"]
    stalls = {
        e["fields"]["device"]: e["fields"]["duration_s"]
        for e in events(by_topic["/session/event"])
        if e["kind"] == "stall"
    }
    assert set(stalls) == {"motor", "belt"}
    assert 2.0 <= stalls["motor"] <= 2.6  # out 2 s, then the next retry and poll
    assert 1.0 <= stalls["belt"] <= 1.1  # 1 s of packets lost, and one period


def test_the_real_drivers_without_failures_give_a_clean_usable_session(tmp_path):
    """The control: the same rig with nothing brought on has no outage at all, so every
    outage of a chaos session is one of its failures."""
    profile = tmp_path / "real-drivers.toml"
    profile.write_text('name = "real-drivers"\n[fake]\ndrivers = "real"\n')
    data = tmp_path / "data"
    done = collect(
        *("run", "--rig", str(profile), "--speed", "sim", "--yes", "--duration", "30"),
        *("--condition", "breathing-lap", "--cadence", "4444", "--participant", "103"),
        *("--data", str(data)),
    )
    assert done.returncode == 0, done.stderr
    assert "verdict: usable" in done.stdout and "outages" not in done.stdout
    by_topic, metadata, _ = read_raw(data / "raw" / "103" / "103_breathing-lap_4444.mcap")
    warned = [
        e
        for e in events(by_topic["/session/event"])
        if e["kind"] not in ("countdown", "end", "session-end")
    ]
    assert warned == []
    assert json.loads(metadata[-1]["devices"])["motor"]["model"].startswith("Dynamixel model 1060")
