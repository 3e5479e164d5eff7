"""A release table built from a real fake-rig log, checked against a direct reading."""

import numpy as np
import pytest

from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.session import load_session
from ommdb_label.agreement import discretise
from ommdb_label.phases import DEVIANT, Region
from ommdb_label.release.session_table import build_table, grid
from tests.conftest import record_fake
from tests.ommdb_collect.mcap_read import json_payloads, read_raw


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    data = tmp_path_factory.mktemp("table") / "data"
    record_fake(data, "401", "breathing-lap", "4444", "--duration", "30")
    return data, SessionId.parse("401_breathing-lap_4444")


def test_rows_are_the_latest_samples_at_or_before_each_grid_time(log):
    data, session = log
    paths = session_files(data, session)
    loaded = load_session(data, session)
    labels = [Region(4.0, 8.0, "inhale"), Region(8.0, 12.0, "top-hold")]
    table = build_table(loaded, grid(loaded), labels, [Region(9.0, 10.0, "deviance")])
    t = table.column("t").to_numpy()
    assert t[0] == 0 and np.allclose(np.diff(t), 0.1)
    # independently: the belt as written, read with the plain mcap reader
    topics, _, _ = read_raw(paths[0])
    belt = sorted(
        (r[2], p["force_n"])
        for r, p in zip(topics["/belt/force"], json_payloads(topics["/belt/force"]), strict=True)
    )
    starts = [
        min(r[2] for r in topics[k])
        for k in ("/belt/force", "/imu", "/motor/body", "/camera/image")
    ]
    grid0 = max(starts)
    for k in range(0, len(t), 37):
        when = grid0 + round(t[k] * 1e9)
        latest = max((b for b in belt if b[0] <= when), key=lambda b: b[0])
        assert table.column("belt_force_n")[k].as_py() == latest[1]
        assert table.column("age_belt_s")[k].as_py() == pytest.approx(
            (when - latest[0]) / 1e9, abs=1e-4
        )
    phase4 = table.column("phase4").to_numpy()
    label_t = (grid0 - loaded.origin_ns) / 1e9 + t
    expected = discretise(label_t, [*labels, Region(9.0, 10.0, "deviance")])
    assert np.array_equal(phase4, expected)
    assert (phase4 == DEVIANT).sum() == pytest.approx(10, abs=1)
    assert set(table.column("cue_phase").to_numpy()) <= {-1, 0, 1, 2, 3}
    assert table.column_names[:9] == [
        "t",
        "belt_force_n",
        "acc_x",
        "acc_y",
        "acc_z",
        "gyro_x",
        "gyro_y",
        "gyro_z",
        "motor_mm",
    ]
