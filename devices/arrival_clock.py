"""Sample times for a device that sends none: the respiration belt.

The belt measures every `period` on its own clock and sends packets that arrive after a link
latency that varies (USB: about 1 ms; more under load). The arrival of the packet whose last
value is sample i, minus i x period, is the time of sample 0 plus that packet's latency. Its
lower envelope over a sliding window is the time of sample 0 plus the smallest latency seen,
which is what the lab streaming layer (LSL) does for its clock offsets. `lag_ns` says how
much later than the envelope predicts a packet came; the belt driver decides from it, and
from the packet after it, whether packets were lost and moves its index on.
"""

from __future__ import annotations

from collections import deque

WINDOW_S = 10.0


class ArrivalClock:
    def __init__(self, period_ns: int, window_s: float = WINDOW_S) -> None:
        self.period_ns = period_ns
        self.window_ns = round(window_s * 1e9)
        self._envelope: deque[tuple[int, int]] = deque()  # (arrival, offset), offsets rising

    def reset(self) -> None:
        """A new start (a reconnect): nothing of the old timing holds."""
        self._envelope.clear()

    @property
    def anchored(self) -> bool:
        return bool(self._envelope)

    @property
    def offset_ns(self) -> int:
        """Realtime of sample 0, as the lower envelope of the window says."""
        return self._envelope[0][1]

    def lag_ns(self, arrival_ns: int, last_index: int) -> int:
        """How much later than predicted a packet ending with sample `last_index` came."""
        return arrival_ns - (self.offset_ns + last_index * self.period_ns)

    def observe(self, arrival_ns: int, last_index: int) -> None:
        offset = arrival_ns - last_index * self.period_ns
        while self._envelope and self._envelope[-1][1] >= offset:
            self._envelope.pop()  # never the minimum again while this one is in the window
        self._envelope.append((arrival_ns, offset))
        while self._envelope[0][0] < arrival_ns - self.window_ns:
            self._envelope.popleft()

    def stamp(self, index: int) -> int:
        return self.offset_ns + index * self.period_ns
