"""A synthetic head-and-shoulders picture, as the robot's camera sees a participant.

The person is drawn once on a layer that moves up and down with the chest (and, nearer the
camera than the wall, further than the wall as the camera rides on the robot's body), and the
whole view moves with the camera: the body's rise and the lap's shake. A frame is the
composed view encoded as JPEG.

Offsets are rendered to a sixteenth of a pixel, area-weighted: a whole-pixel picture moves
in steps, so a breath or the body's slow rise shows as a staircase whose timing lives only in
when each step falls, where a real sensor's picture moves smoothly. Quarter pixels (round 28)
were still a staircase: at 10 frames a second most frames of a breath's slow start and end
repeated the one before, and a reader of the picture saw a breath begin a few frames late.
Each distinct offset is encoded once and memoised, which keeps a still table session to a few
hundred pictures.
"""

from __future__ import annotations

import threading

import numpy as np
import simplejpeg

MARGIN = 24  # pixels of world around the view, the most any offset may move it
STEPS_PER_PX = 16  # offsets are rendered to a sixteenth of a pixel
Key = tuple[int, int, int]  # (person dy, view dx, view dy) in sixteenths of a pixel
VIEWS_KEPT = 16  # composed views memoised; a pose moves a few steps a frame


def _ellipse(yy: np.ndarray, xx: np.ndarray, cy: float, cx: float, ry: float, rx: float):
    return ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1.0


def _between(low: np.ndarray, high: np.ndarray, step: int) -> np.ndarray:
    """`step` sixteenths of the way from `low` to `high`, times `STEPS_PER_PX` (uint16, so
    the caller rounds once)."""
    if step == 0:
        return low.astype(np.uint16) * STEPS_PER_PX
    return low.astype(np.uint16) * (STEPS_PER_PX - step) + high.astype(np.uint16) * step


class SyntheticScene:
    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        seed: int = 0,
        quality: int = 85,
        person_range_px: tuple[int, int] = (-8, 6),
        max_view_px: int = 0,
        person_visible: bool = True,
    ):
        low, high = person_range_px
        if not (-MARGIN < low <= high < MARGIN - 1 and 0 <= max_view_px < MARGIN - 1):
            raise ValueError(f"offsets must stay below the {MARGIN} px margin")
        self.width, self.height, self.quality = width, height, quality
        self.person_range_px, self.max_view_px = (low, high), max_view_px
        rng = np.random.default_rng(seed)
        h, w = height + 2 * MARGIN, width + 2 * MARGIN
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        # A wall with a soft gradient, a shelf, a poster and a window with bars: still
        # features, level and upright, for the camera's own motion (the room, beside the head).
        wall = np.array([186, 178, 165], np.float32) + rng.uniform(-6, 6, 3)
        bg = wall * (0.85 + 0.15 * (1 - yy / h))[..., None]
        shelf = (xx > 0.03 * w) & (xx < 0.24 * w) & (yy > 0.07 * h) & (yy < 0.09 * h)
        bg[shelf] = (110, 80, 55)
        poster = (xx > 0.08 * w) & (xx < 0.2 * w) & (yy > 0.14 * h) & (yy < 0.4 * h)
        bg[poster] = (60, 110, 150)
        window = (xx > 0.76 * w) & (xx < 0.96 * w) & (yy > 0.08 * h) & (yy < 0.44 * h)
        bg[window] = (205, 220, 235)
        bars = (
            (np.abs(yy - 0.2 * h) < 3) | (np.abs(yy - 0.32 * h) < 3) | (np.abs(xx - 0.86 * w) < 3)
        )
        bg[window & bars] = (235, 235, 230)
        bg += rng.normal(0, 3, bg.shape)
        self._background = np.clip(bg, 0, 255).astype(np.uint8)

        ph = h + 2 * MARGIN
        py, px = np.mgrid[0:ph, 0:w].astype(np.float32)
        cx = w / 2 + rng.uniform(-20, 20)
        skin = np.array([224, 172, 140], np.float32) * rng.uniform(0.6, 1.05)
        shirt = np.array(rng.uniform(40, 200, 3), np.float32)
        torso = _ellipse(py, px, 0.95 * ph, cx, 0.42 * ph, 0.36 * w)
        neck = (np.abs(px - cx) < 0.035 * w) & (py > 0.38 * ph) & (py < 0.6 * ph)
        head = _ellipse(py, px, 0.36 * ph, cx, 0.17 * ph, 0.075 * w)
        person = np.zeros((ph, w, 3), np.float32)
        stripes = (np.sin(py / 7.0) > 0.3)[..., None]
        person[torso] = (shirt * np.where(stripes, 0.75, 1.0))[torso]
        person[neck | head] = skin
        eyes = _ellipse(py, px, 0.34 * ph, cx - 0.03 * w, 0.012 * ph, 0.008 * w) | _ellipse(
            py, px, 0.34 * ph, cx + 0.03 * w, 0.012 * ph, 0.008 * w
        )
        person[eyes] = (40, 30, 30)
        hair = head & (py < 0.27 * ph)
        person[hair] = (50, 35, 25)
        self._person = np.clip(person, 0, 255).astype(np.uint8)
        self._mask = (torso | neck | head)[..., None] & person_visible
        self._cache: dict[Key, bytes] = {}
        self._whole: dict[int, np.ndarray] = {}  # the view with the person at whole pixels
        self._views: dict[int, np.ndarray] = {}  # ... and between: the last VIEWS_KEPT
        self._lock = threading.Lock()

    def _key(self, person_dy: float, view_dx: float, view_dy: float) -> Key:
        def steps(v: float, lo: int, hi: int) -> int:
            return round(min(max(v, lo), hi) * STEPS_PER_PX)

        (low, high), most = self.person_range_px, self.max_view_px
        return (
            steps(person_dy, low, high),
            steps(view_dx, -most, most),
            steps(view_dy, -most, most),
        )

    def render(self, person_dy: float, view_dx: float, view_dy: float) -> bytes:
        """JPEG of the view with the person `person_dy` px lower than at rest (negative: up)
        and the whole picture moved `view_dx` px right and `view_dy` px down; offsets beyond
        the declared ranges are clamped to them."""
        key = self._key(person_dy, view_dx, view_dy)
        with self._lock:
            cached = self._cache.get(key)
        if cached is not None:
            return cached
        jpeg = self._encode(self._frame(key))
        with self._lock:
            self._cache[key] = jpeg
        return jpeg

    def prewarm(self, stop: threading.Event | None = None) -> None:
        """With the view still (the robot at rest on the table), encode each of the person's
        poses up front (225, about 0.4 s), unless stopped. When the view moves, the poses are
        too many: each is composed and encoded when first shown, in about 1.3 ms for a lap's
        poses in sixteenths (docs/benchmarks.md, round 35), which keeps up to 10x."""
        if self.max_view_px:
            return
        low, high = self.person_range_px
        for person_q in range(low * STEPS_PER_PX, high * STEPS_PER_PX + 1):
            if stop is not None and stop.is_set():
                return
            self.render(person_q / STEPS_PER_PX, 0, 0)

    @property
    def distinct_frames(self) -> int:
        return len(self._cache)

    def _whole_view(self, person_dy: int) -> np.ndarray:
        view = self._whole.get(person_dy)
        if view is None:
            h = self.height + 2 * MARGIN
            rows = slice(MARGIN - person_dy, MARGIN - person_dy + h)
            view = np.where(self._mask[rows], self._person[rows], self._background)
            self._whole[person_dy] = view
        return view

    def _view(self, person_q: int) -> np.ndarray:
        """The composed view, the person `person_q` sixteenths of a pixel down: the two
        whole-pixel compositions either side, weighted by how near each is. Only the last
        few are kept (0.8 MB each): all of a session's would be a few hundred."""
        view = self._views.get(person_q)
        if view is None:
            whole, step = divmod(person_q, STEPS_PER_PX)
            mixed = _between(self._whole_view(whole), self._whole_view(whole + 1), step)
            view = ((mixed + STEPS_PER_PX // 2) // STEPS_PER_PX).astype(np.uint8)
            with self._lock:  # two threads may render one scene; the pop must not race
                if len(self._views) >= VIEWS_KEPT:
                    self._views.pop(next(iter(self._views)))
                self._views[person_q] = view
        return view

    def _frame(self, key: Key) -> np.ndarray:
        """The picture for a pose: the view cut out where the camera looks, bilinear between
        the whole-pixel cuts around it."""
        person_q, dx_q, dy_q = key
        view = self._view(person_q)
        (x, fx), (y, fy) = divmod(dx_q, STEPS_PER_PX), divmod(dy_q, STEPS_PER_PX)
        h, w = self.height, self.width

        def cut(down: int, right: int) -> np.ndarray:
            top, left = MARGIN - y - down, MARGIN - x - right
            return view[top : top + h, left : left + w]

        # the content moves right as x grows and down as y grows; each whole-pixel cut is
        # weighted by its overlap, in STEPS_PER_PX ** 2 parts, summed in place (weights of 0
        # skipped); 255 x 256 parts and the rounding half still fit in uint16
        weights = {
            (0, 0): (STEPS_PER_PX - fx) * (STEPS_PER_PX - fy),
            (0, 1): fx * (STEPS_PER_PX - fy),
            (1, 0): (STEPS_PER_PX - fx) * fy,
            (1, 1): fx * fy,
        }
        mixed = np.full((h, w, 3), STEPS_PER_PX**2 // 2, np.uint16)  # rounds the division
        term = np.empty_like(mixed)
        for (down, right), weight in weights.items():
            if weight:
                np.multiply(cut(down, right), weight, out=term, dtype=np.uint16)
                mixed += term
        mixed //= STEPS_PER_PX**2
        return mixed.astype(np.uint8)

    def _encode(self, frame: np.ndarray) -> bytes:
        """JPEG by simplejpeg with 4:2:0 chroma, as picamera2's software JPEG encoder."""
        return simplejpeg.encode_jpeg(
            np.ascontiguousarray(frame), self.quality, "RGB", colorsubsampling="420"
        )
