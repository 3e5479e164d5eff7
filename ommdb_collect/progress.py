"""The live progress display of `collect run`: protocol position and how each device keeps up."""

from __future__ import annotations

from rich.console import Group
from rich.table import Table
from rich.text import Text

from devices.clock import Clock
from ommdb_collect.recorder import Recorder
from protocols.runner import ProtocolRunner


def progress_view(clock: Clock, runner: ProtocolRunner, recorder: Recorder) -> Group:
    s = runner.settings
    state = runner.state
    left = s.duration_s
    if state.cadence_start_mono_ns is not None:
        elapsed = (clock.monotonic_ns() - state.cadence_start_mono_ns) / 1e9
        left = min(s.duration_s, max(0.0, s.duration_s - elapsed))
    cycle = f"cycle {state.cycle + 1}" if state.cycle >= 0 else ""
    head = Text.assemble(
        (f"{s.condition.name} ", "bold"),
        (f"{s.cadence.name}  ", "bold cyan"),
        (f"{state.phase:<12}", "bold magenta"),
        f" {cycle:<9} {left:5.1f} s left",
    )
    table = Table(box=None, pad_edge=False)
    for col in ("device", "samples", "rate Hz", "nominal", "dropped", "errors"):
        table.add_column(col, justify="right" if col != "device" else "left")
    for st in recorder.stats.values():
        table.add_row(
            st.name,
            str(st.received),
            f"{st.rate_hz():.1f}",
            f"{st.nominal_rate_hz:g}",
            str(st.dropped),
            str(st.errors),
            style="red" if st.dropped or st.errors else None,
        )
    return Group(head, table)
