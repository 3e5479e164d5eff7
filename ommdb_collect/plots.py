"""`collect inspect FILE --plot OUT.png`: a session on one page, for a person to check by eye.

Panels: the belt force with the cued phases shaded; the IMU; the motor position against its
goal; the camera's frame intervals. Stalls and operator marks are drawn across all of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ommdb_collect.errors import CollectError
from ommdb_collect.log.records import time_ns
from ommdb_collect.log.session import Session
from ommdb_collect.log.vocabulary import PHASES

PHASE_COLOURS = {
    "inhale": "#1f77b4",
    "top-hold": "#2ca02c",
    "exhale": "#ff7f0e",
    "bottom-hold": "#9467bd",
}


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only), or one line naming the extra."""
    try:
        import matplotlib
    except ImportError as e:
        raise CollectError("plots need matplotlib: pip install 'ommdb-toolkit[plot]'") from e
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def shade_cues(ax, session: Session) -> None:
    """The cued phases as coloured bands, in seconds from the session's origin."""
    timeline = session.cue_timeline()
    for start, end, code in zip(timeline.starts_ns, timeline.ends_ns, timeline.codes, strict=True):
        phase = PHASES[code]
        ax.axvspan(*session.seconds([start, end]), color=PHASE_COLOURS[phase], alpha=0.15, lw=0)


def mark_events(axes, session: Session) -> None:
    for e in session.events:
        if e.event.kind == "stall":
            span = [time_ns(e.event.fields["start"]), time_ns(e.event.fields["end"])]
            for ax in axes:
                ax.axvspan(*session.seconds(span), color="red", alpha=0.3, lw=0)
        elif e.event.kind == "mark":
            for ax in axes:
                ax.axvline(session.seconds(e.time_ns), color="black", ls="--", lw=1)
                ax.text(
                    session.seconds(e.time_ns),
                    1.0,
                    " mark",
                    transform=ax.get_xaxis_transform(),
                    va="top",
                    fontsize=8,
                )


def plot_session(session: Session, out: Path) -> list[str]:
    """Write the page to `out` (PNG); returns the panels' titles."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True, constrained_layout=True)
    fig.suptitle(f"session {session.id}: {session.metadata.end_reason}", fontsize=13)
    belt, imu, motor, camera = axes
    if "belt" in session.streams:
        s = session.streams["belt"]
        belt.plot(session.seconds(s.times_ns), s.column("force_n"), color="black", lw=1)
    shade_cues(belt, session)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.3) for c in PHASE_COLOURS.values()]
    fig.legend(handles, list(PHASE_COLOURS), loc="outside lower center", ncol=4, fontsize=9)
    belt.set(
        title="respiration belt, cued phases shaded (red: a stall; dashed: an operator mark)",
        ylabel="force (N)",
    )
    if "imu" in session.streams:
        s = session.streams["imu"]
        for axis in ("acc_x", "acc_y", "acc_z"):
            imu.plot(session.seconds(s.times_ns), s.column(axis), lw=0.8, label=axis)
        imu.legend(loc="upper right", ncol=3, fontsize=8)
    imu.set(title="IMU linear acceleration", ylabel="m/s²")
    if "motor" in session.streams:
        s = session.streams["motor"]
        t = session.seconds(s.times_ns)
        motor.plot(t, s.column("position_mm"), label="present position", lw=1)
        motor.plot(t, s.column("goal_mm"), label="goal", lw=1, ls=":")
        motor.legend(loc="upper right", fontsize=8)
    motor.set(title="body motor", ylabel="position (mm)")
    if "camera" in session.streams:
        s = session.streams["camera"]
        t = session.seconds(s.times_ns)
        camera.plot(t[1:], np.diff(s.times_ns) / 1e6, ".", ms=2, color="tab:gray")
    camera.set(title="camera frame intervals", ylabel="ms", xlabel="time from recording start (s)")
    mark_events(axes, session)
    titles = [ax.get_title() for ax in axes]
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return titles
