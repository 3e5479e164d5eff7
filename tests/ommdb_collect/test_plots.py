"""`collect inspect --plot` and `label preview --plot` write PNGs with their panels, read back
with an independent reader (Pillow): what is drawn is where the session puts it."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ommdb_collect.plots import PHASE_COLOURS
from tests.conftest import collect, record_fake
from tests.ommdb_label.conftest import label


def looks_drawn(path, size) -> None:
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size == size
        pixels = np.asarray(image.convert("L"), dtype=float)
    assert pixels.std() > 20  # not a blank page
    assert (pixels < 100).mean() > 0.005  # lines and text were drawn


def tint(hex_colour: str, alpha: float) -> tuple[int, ...]:
    """A colour drawn at `alpha` over the white page."""
    rgb = [int(hex_colour[k : k + 2], 16) for k in (1, 3, 5)]
    return tuple(round(255 - alpha * (255 - c)) for c in rgb)


def near(pixels: np.ndarray, colour: tuple[int, ...], tolerance: int = 6) -> np.ndarray:
    return (np.abs(pixels - np.array(colour)) <= tolerance).all(axis=-1)


def stall_band_s(path, span_s: float) -> tuple[list[tuple[int, int]], tuple[float, float]]:
    """The rows of each panel the red stall band crosses, and its start and end in seconds:
    columns mapped to time by the camera panel's grey dots, which span the whole session."""
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("RGB"), dtype=int)
    red = near(pixels, tint("#ff0000", 0.3), 12)
    rows = np.flatnonzero(red.any(axis=1))
    runs = [(int(r[0]), int(r[-1])) for r in np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1)]
    camera = slice(runs[-1][0], runs[-1][1] + 1)
    dark = (pixels[camera] < 60).all(axis=-1)
    left, right = np.flatnonzero(dark.mean(axis=0) > 0.9)[[0, -1]]  # the panel's frame
    dots = np.flatnonzero(near(pixels[camera, left + 2 : right - 1], (127, 127, 127)).any(axis=0))
    first, last = dots[0] + left + 2, dots[-1] + left + 2
    band = np.flatnonzero(red[camera].any(axis=0))
    to_s = span_s / (last - first)
    return runs, ((band[0] - first) * to_s, (band[-1] - first) * to_s)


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
    # the stall, 4 to 6 s after the first frame, across the IMU, motor and camera panels (on
    # the belt's it blends with the cue's shade); 17 s recorded: 3 of countdown, 12, 2 of rest
    runs, (start_s, end_s) = stall_band_s(out, 17.0)
    assert len(runs) == 3 and all(b - a > 150 for a, b in runs)
    assert start_s == pytest.approx(4.0, abs=0.1) and end_s == pytest.approx(6.0, abs=0.1)
    with Image.open(out) as image:
        pixels = np.asarray(image.convert("RGB"), dtype=int)
    above, below = pixels[: runs[0][0]], pixels[runs[0][0] : runs[-1][1]]  # not the legend
    for phase in ("inhale", "top-hold", "exhale"):  # the cues of 12 s of 4444, belt only
        shade = tint(PHASE_COLOURS[phase], 0.15)
        # below, only the IMU's and motor's lines' anti-aliased edges come near the shade
        drawn, stray = near(above, shade).sum(), near(below, shade).sum()
        assert drawn > 5000 and drawn > 10 * stray, phase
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
