"""`label preview SESSION --plot OUT.png`: a session's belt curve with each annotator's phases
and the pre-annotation as coloured bands, and where two annotators disagree, in red."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.agreement import discretise
from ommdb_label.belt_series import belt_series
from ommdb_label.errors import LabelError
from ommdb_label.label_store import AnnotatorLabels
from ommdb_label.phases import DEVIANT, PHASES4
from ommdb_label.segmenter import pre_annotate

COLOURS = ["#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd"]  # inhale, top hold, exhale, bottom hold


def _bands(ax, t: np.ndarray, codes: np.ndarray, row: float) -> None:
    for code, colour in enumerate(COLOURS):
        ax.fill_between(
            t, row - 0.4, row + 0.4, where=codes == code, color=colour, step="post", lw=0
        )
    ax.fill_between(
        t, row - 0.4, row + 0.4, where=codes == DEVIANT, color="black", step="post", lw=0
    )


def plot_preview(session: Session, labels: list[AnnotatorLabels], out: Path) -> list[str]:
    """Write the preview to `out` (PNG); returns the rows of the band panel, top to bottom."""
    try:
        import matplotlib
    except ImportError as e:
        raise LabelError("plots need matplotlib: pip install 'ommdb-toolkit[plot]'") from e
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = belt_series(session)
    t = series.t_s
    rows = [(f"annotator {k + 1}", [*a.regions, *a.deviance]) for k, a in enumerate(labels)]
    rows.append(("pre-annotation", pre_annotate(series)))
    codes = [discretise(t, regions) for _, regions in rows]
    fig, (top, bands) = plt.subplots(
        2,
        1,
        figsize=(12, 5.5),
        sharex=True,
        constrained_layout=True,
        gridspec_kw={"height_ratios": [3, 2]},
    )
    fig.suptitle(f"session {session.id}: labels against the belt", fontsize=13)
    top.plot(t, series.force_n, color="black", lw=1, label="force")
    top.plot(t, series.smoothed_n, color="tab:gray", lw=1, ls=":", label="smoothed")
    top.set(title="respiration belt", ylabel="force (N)")
    top.legend(loc="upper right", fontsize=8)
    names = [name for name, _ in rows]
    for i, c in enumerate(codes):
        _bands(bands, t, c, len(rows) - i)
    if len(labels) >= 2:
        a, b = codes[0], codes[1]
        differ = (a >= 0) & (b >= 0) & (a != b)
        bands.fill_between(t, -0.4, 0.4, where=differ, color="red", step="post", lw=0)
        names.append("disagreement")
        share = differ.sum() / max(((a >= 0) & (b >= 0)).sum(), 1)
        bands.set_title(f"phases; annotators disagree on {share:.1%} of the compared samples")
    else:
        bands.set_title("phases")
    ticks = list(range(len(rows), 0, -1)) + ([0] if len(labels) >= 2 else [])
    bands.set_yticks(ticks, names)
    bands.set_xlabel("time from recording start (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in [*COLOURS, "black"]]
    fig.legend(handles, [*PHASES4, "deviance"], loc="outside lower center", ncol=5, fontsize=9)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return names
