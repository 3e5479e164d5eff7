"""Region times survive the export-file path within 1 ms: the tasks `label export --to-dir`
writes, annotated with known regions in Label Studio's JSON export form, come back from
`label import --from-file` at the same times."""

from __future__ import annotations

import json

from ommdb_label.phases import Region
from ommdb_label.tasks import region_results
from tests.conftest import record_fake
from tests.ommdb_label.conftest import label


def test_known_regions_come_back_at_their_times(tmp_path):
    data = tmp_path / "data"
    record_fake(data, "301", "not-breathing-table", "4444", "--duration", "50")  # 12 x 4 s
    done = label("export", "--data", str(data), "--to-dir", str(tmp_path / "ls"))
    assert done.returncode == 0, done.stderr
    tasks = json.loads((tmp_path / "ls" / "tasks.json").read_text())
    session = tasks[0]["data"]["session"]
    times = tasks[0]["data"]["belt"]["time"]
    start = times[0] + 3.0037  # not on the belt's sample grid, to the 0.1 ms
    known = []
    for k, phase in enumerate(["inhale", "top-hold", "exhale", "bottom-hold"] * 3):
        known.append(Region(round(start + 4 * k, 4), round(start + 4 * (k + 1), 4), phase))
    exported = [
        {
            "id": 1,
            "data": tasks[0]["data"],
            "annotations": [
                {
                    "id": 9,
                    "completed_by": {"id": 4, "email": "r@lab"},
                    "result": region_results(known),
                }
            ],
        }
    ]
    (tmp_path / "export.json").write_text(json.dumps(exported))
    done = label("import", "--data", str(data), "--from-file", str(tmp_path / "export.json"))
    assert done.returncode == 0, done.stderr
    stored = json.loads((data / "labels" / session / "r_lab.json").read_text())["regions"]
    assert [r["label"] for r in stored] == [r.label for r in known]
    for got, want in zip(stored, known, strict=True):
        assert abs(got["start_s"] - want.start_s) < 1e-3 and abs(got["end_s"] - want.end_s) < 1e-3
