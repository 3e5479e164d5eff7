"""The live view of `collect run`, readable at 80 columns: where the protocol is, how each
stream keeps up right now (rate over the last 2 s, age of its last sample, drops, stalls),
the clock's offset, and the belt's last 20 s above the cued phases, so the operator sees the
breathing follow the chimes; with `--estimator`, the live estimate's phases under them, and
its last phase, probability, latency and drops. A stale stream turns red before the mean
rate would show it.

Once the end chime has played, or the recording stops, the view stays as it was: the devices
then stop one by one, and a view still drawn would mark every stream stale just as the
session went well."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from devices.clock import Clock
from ommdb_collect.live_estimate import LiveEstimate
from ommdb_collect.operator_keys import OperatorMarks
from ommdb_collect.recorder import HISTORY_S, Recorder
from ommdb_collect.run import RunResult
from protocols.runner import ProtocolRunner

OnStart = Callable[[RunResult, ProtocolRunner], None]

STRIP_COLUMNS = 60
BLOCKS = " ▁▂▃▄▅▆▇█"
CUE_MARKS = {"inhale": "i", "top-hold": "‾", "exhale": "e", "bottom-hold": "_"}
ESTIMATE_MARKS = {"inhale": "i", "hold": "-", "exhale": "e"}


class LiveView:
    """The view's renderable: drawn afresh while the session runs, frozen once it ends."""

    def __init__(
        self,
        clock: Clock,
        runner: ProtocolRunner,
        recorder: Recorder,
        live: LiveEstimate | None = None,
    ) -> None:
        self.clock, self.runner, self.recorder, self.live = clock, runner, recorder, live
        self.frozen: Group | None = None

    def __call__(self) -> Group:
        if self.frozen is not None:
            return self.frozen
        view = progress_view(self.clock, self.runner, self.recorder, self.live)
        if self.runner.state.phase == "finished" or self.recorder.stopping:
            self.frozen = view
        return view


def progress_view(
    clock: Clock, runner: ProtocolRunner, recorder: Recorder, live: LiveEstimate | None = None
) -> Group:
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
    now = clock.realtime_ns()
    keys = Text("press m to mark a moment (logged as an operator mark)", style="dim")
    estimate = _estimate_lines(live, now) if live is not None else []
    return Group(
        head,
        _streams(recorder, now),
        _clock_line(recorder),
        *_belt_strip(recorder, now),
        *estimate,
        keys,
    )


def _streams(recorder: Recorder, now_ns: int) -> Table:
    table = Table(box=None, pad_edge=False)
    for col in ("stream", "samples", "Hz 2 s", "nominal", "last", "drops", "stalls"):
        table.add_column(col, justify="left" if col == "stream" else "right")
    for st in recorder.stats.values():
        age = st.age_s(now_ns)
        stale = age is None or age > max(2 / st.nominal_rate_hz, 0.5)
        table.add_row(
            st.name,
            str(st.received),
            f"{st.recent_rate_hz(now_ns) if st.nominal_rate_hz >= 1 else st.rate_hz():.1f}",
            f"{st.nominal_rate_hz:g}",
            "none" if age is None else f"{age:.1f} s" + ("!" if stale else ""),
            str(st.dropped),
            str(st.stalls),
            style="red" if stale or st.dropped or st.errors else None,
        )
    return table


def _clock_line(recorder: Recorder) -> Text:
    last = recorder.latest("tracking")
    if last is None:
        return Text("clock: no tracking sample yet", style="yellow")
    ok = getattr(last, "synchronised", False)
    text = f"clock: offset {last.offset_s * 1e3:+.3f} ms to {last.reference or '?'}"
    return Text(text + ("" if ok else ", NOT synchronised"), style=None if ok else "red")


def _belt_strip(recorder: Recorder, now_ns: int) -> list[Text]:
    """Two lines: the belt force over the last 20 s as bars, and the cued phase under it."""
    belt = recorder.stats.get("belt")
    if belt is None or not belt.history:
        return [Text("belt: no samples yet", style="yellow")]
    samples = list(belt.history)
    span_ns = round(HISTORY_S * 1e9)
    start = now_ns - span_ns
    forces = [getattr(v, "force_n", 0.0) for _, v in samples]
    low, high = min(forces), max(forces)
    bars, cues = [], []
    for col in range(STRIP_COLUMNS):
        at = start + (col + 1) * span_ns // STRIP_COLUMNS
        values = [f for (t, _), f in zip(samples, forces, strict=True) if t <= at]
        if not values or at < samples[0][0]:
            bars.append(" ")
        else:
            level = (values[-1] - low) / (high - low) if high > low else 0.0
            bars.append(BLOCKS[1 + round(level * (len(BLOCKS) - 2))])
        cues.append(_cue_mark(recorder, at))
    return [
        Text(f"belt {high:5.1f} N ") + Text("".join(bars), style="green"),
        Text(f"cue  {low:5.1f} N ") + Text("".join(cues), style="magenta"),
    ]


def _estimate_lines(live: LiveEstimate, now_ns: int) -> list[Text]:
    """The estimated phase over the belt strip's 20 s, and a line on the estimator."""
    span_ns = round(HISTORY_S * 1e9)
    history = list(live.stats.history)
    marks = []
    for col in range(STRIP_COLUMNS):
        at = now_ns - span_ns + (col + 1) * span_ns // STRIP_COLUMNS
        phase = next((p for t, p in reversed(history) if t <= at), None)
        marks.append(" " if phase is None or at - history[-1][0] > 1e9 else ESTIMATE_MARKS[phase])
    strip = Text(f"{'estimate':<13}") + Text("".join(marks), style="cyan")  # under the belt's
    stats, last = live.stats, live.stats.last
    if stats.outage:
        return [strip, Text(f"estimator: stopped ({stats.outage})", style="red")]
    if last is None:
        return [strip, Text("estimator: no estimate yet", style="yellow")]
    line = (
        f"estimate: {last.phase} ({last.probabilities[last.phase]:.2f}), "
        f"{last.compute_ms:.1f} ms, {last.latency_ms:.0f} ms after the frame; "
        f"{stats.estimates} estimates, {stats.dropped} dropped"
    )
    return [strip, Text(line, style="red" if stats.dropped else None)]


def _cue_mark(recorder: Recorder, at_ns: int) -> str:
    """The phase cued at `at_ns`: the last cue until the next, the last one for its length."""
    cues = recorder.cues
    current = next((c for c in reversed(cues) if c.actual_start_ns <= at_ns), None)
    if current is None:
        return " "
    if current is cues[-1] and at_ns >= current.actual_start_ns + current.planned_duration_s * 1e9:
        return " "
    return CUE_MARKS[current.phase.value]


@contextmanager
def live_view(clock: Clock, console: Console) -> Iterator[OnStart]:
    """The live view and the operator's keys while a session runs, on a terminal only: yields
    what the session calls once its runner exists, and stops both however the block ends."""
    started: list[OperatorMarks | Live] = []

    def on_start(result: RunResult, runner: ProtocolRunner) -> None:
        if not console.is_terminal:
            return
        live = Live(
            get_renderable=LiveView(clock, runner, result.recorder, result.live),
            console=console,
            refresh_per_second=4,
        )
        live.start()
        began = clock.monotonic_ns()
        marks = OperatorMarks(
            result.recorder.event,
            lambda: (clock.monotonic_ns() - began) / 1e9,
            sys.stdin.fileno() if sys.stdin.isatty() else None,
        )
        marks.start()
        started.extend([marks, live])

    try:
        yield on_start
    finally:
        for part in started:
            part.stop()
