"""`collect inspect --plot` and `label preview --plot` write non-blank PNGs with their panels,
read back with an independent reader (Pillow)."""

from __future__ import annotations

import numpy as np
from PIL import Image

from tests.conftest import collect, record_fake
from tests.ommdb_label.conftest import label


def looks_drawn(path, size) -> None:
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size == size
        pixels = np.asarray(image.convert("L"), dtype=float)
    assert pixels.std() > 20  # not a blank page
    assert (pixels < 100).mean() > 0.005  # lines and text were drawn


def test_inspect_plot_draws_the_four_panels(tmp_path):
    data = tmp_path / "data"
    stall = tmp_path / "stall.toml"
    stall.write_text("[fake]\ncamera_stall_s = [4.0, 6.0]\n")
    record_fake(data, "101", "breathing-lap", "4444", "--duration", "12", "--rig", str(stall))
    log = data / "raw" / "101" / "101_breathing-lap_4444.mcap"
    out = tmp_path / "session.png"
    done = collect("inspect", str(log), "--plot", str(out))
    assert done.returncode == 0, done.stderr
    looks_drawn(out, (1100, 1100))
    again = collect("inspect", str(log), "--plot", str(out))
    assert again.returncode == 2 and "exists; nothing is overwritten" in again.stderr

    from ommdb_collect.log.session import read_session
    from ommdb_collect.plots import plot_session

    titles = plot_session(read_session([log]), tmp_path / "again.png")
    assert [t.split(",")[0].split(" (")[0] for t in titles] == [
        "respiration belt",
        "IMU linear acceleration",
        "body motor",
        "camera frame intervals",
    ]


def test_label_preview_draws_each_annotator_and_the_disagreement(tmp_path):
    from ommdb_collect.log.layout import SessionId
    from ommdb_collect.log.session import load_session
    from ommdb_label.cleaning import Cleaned
    from ommdb_label.label_store import write_labels
    from ommdb_label.phases import DEVIANCE
    from ommdb_label.truth import true_regions

    data = tmp_path / "data"
    record_fake(data, "102", "not-breathing-table", "323", "--duration", "20")
    session = "102_not-breathing-table_323"
    truth = [
        r for r in true_regions(load_session(data, SessionId.parse(session))) if r.label != DEVIANCE
    ]
    write_labels(data, session, "a@lab", 1, Cleaned(truth))
    shifted = [type(r)(r.start_s + 0.3, r.end_s + 0.3, r.label) for r in truth]
    write_labels(data, session, "b@lab", 2, Cleaned(shifted))
    out = tmp_path / "preview.png"
    done = label("preview", session, "--plot", str(out), "--data", str(data))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (
        f"wrote {out}: annotator 1, annotator 2, pre-annotation, disagreement"
    )
    looks_drawn(out, (1200, 550))
