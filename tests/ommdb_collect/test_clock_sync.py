import pytest

from ommdb_collect.clock_sync import ClockError, check_tracking, parse_tracking, read_chrony
from tests.conftest import SYNCED, UNSYNCED, fake_chronyc


def test_parses_chronyc_csv():
    t = parse_tracking(SYNCED)
    assert t.reference == "laptop.local" and t.leap_status == "Normal" and t.synchronised
    assert t.offset_s == pytest.approx(-42e-6) and t.rms_offset_s == pytest.approx(51e-6)
    assert t.root_delay_s == pytest.approx(3e-4) and t.frequency_ppm == pytest.approx(-12.345)
    assert check_tracking(t) is None


def test_unsynchronised_and_large_offsets_are_refused():
    assert "not synchronised" in check_tracking(parse_tracking(UNSYNCED))
    far = parse_tracking(SYNCED.replace("-0.000042000", "0.002500000"))
    assert check_tracking(far) == "clock offset +2.500 ms exceeds 1 ms (reference laptop.local)"
    assert check_tracking(far, max_offset_s=5e-3) is None


def test_malformed_output_is_one_line():
    with pytest.raises(ClockError, match="14"):
        parse_tracking("C0A80001,laptop")
    with pytest.raises(ClockError, match="unreadable"):
        parse_tracking(SYNCED.replace("-0.000042000", "abc"))


def test_reads_the_chronyc_on_path(tmp_path, monkeypatch):
    env = fake_chronyc(tmp_path / "ok", SYNCED)
    monkeypatch.setenv("PATH", env["PATH"])
    assert read_chrony().reference == "laptop.local"
    env = fake_chronyc(tmp_path / "down", None, 1, "506 Cannot talk to daemon")
    monkeypatch.setenv("PATH", env["PATH"])
    with pytest.raises(ClockError, match=r"506 Cannot talk to daemon.*systemctl start chrony"):
        read_chrony()
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(ClockError) as no_chrony:
        read_chrony()
    assert str(no_chrony.value) == (
        "chronyc not found; install chrony (apt install chrony), see docs/pi-setup.md"
    )
