"""A synthetic head-and-shoulders picture, as the robot's camera sees a participant.

The person is drawn once on a layer that is shifted up and down with the chest, and the whole
view is shifted by the camera's own shake; a frame is the composed view encoded as JPEG.
Offsets are whole pixels within declared ranges, so encoded frames are memoised per offset
and `prewarm` can encode them all up front: a lap session needs a few hundred distinct
pictures, which lets the fake camera keep 30 fps even at 50x speed.
"""

from __future__ import annotations

import io
import threading

import numpy as np
from PIL import Image

MARGIN = 24  # pixels of world around the view, the most any offset may move it


def _ellipse(yy: np.ndarray, xx: np.ndarray, cy: float, cx: float, ry: float, rx: float):
    return ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1.0


class SyntheticScene:
    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        seed: int = 0,
        quality: int = 85,
        person_range_px: tuple[int, int] = (-8, 6),
        max_shake_px: int = 0,
        person_visible: bool = True,
    ):
        low, high = person_range_px
        if not (-MARGIN < low <= high < MARGIN and 0 <= max_shake_px < MARGIN):
            raise ValueError(f"offsets must stay below the {MARGIN} px margin")
        self.width, self.height, self.quality = width, height, quality
        self.person_range_px, self.max_shake_px = (low, high), max_shake_px
        rng = np.random.default_rng(seed)
        h, w = height + 2 * MARGIN, width + 2 * MARGIN
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        # A wall with a soft gradient, a door frame and a poster: still features for the shake.
        wall = np.array([186, 178, 165], np.float32) + rng.uniform(-6, 6, 3)
        bg = wall * (0.85 + 0.15 * (1 - yy / h))[..., None]
        door = (xx > 0.78 * w) & (xx < 0.92 * w) & (yy > 0.05 * h)
        bg[door] = (120, 92, 70)
        poster = (xx > 0.08 * w) & (xx < 0.2 * w) & (yy > 0.12 * h) & (yy < 0.4 * h)
        bg[poster] = (60, 110, 150)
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
        self._cache: dict[tuple[int, int, int], bytes] = {}
        self._views: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()

    def _key(self, person_dy: float, shake_dx: float, shake_dy: float) -> tuple[int, int, int]:
        def clamp(v: float, lo: int, hi: int) -> int:
            return round(min(max(v, lo), hi))

        (low, high), shake = self.person_range_px, self.max_shake_px
        return (
            clamp(person_dy, low, high),
            clamp(shake_dx, -shake, shake),
            clamp(shake_dy, -shake, shake),
        )

    def render(self, person_dy: float, shake_dx: float, shake_dy: float) -> bytes:
        """JPEG of the view with the person raised by -`person_dy` px and the view shaken;
        offsets beyond the declared ranges are clamped to them."""
        key = self._key(person_dy, shake_dx, shake_dy)
        with self._lock:
            cached = self._cache.get(key)
        if cached is not None:
            return cached
        jpeg = self._encode(*key)
        with self._lock:
            self._cache[key] = jpeg
        return jpeg

    def prewarm(self, stop: threading.Event | None = None) -> None:
        """Encode every picture the declared ranges allow (about 1 ms each), unless stopped."""
        (low, high), shake = self.person_range_px, self.max_shake_px
        for dy in range(low, high + 1):
            for sx in range(-shake, shake + 1):
                for sy in range(-shake, shake + 1):
                    if stop is not None and stop.is_set():
                        return
                    self.render(dy, sx, sy)

    @property
    def distinct_frames(self) -> int:
        return len(self._cache)

    def _view(self, person_dy: int) -> np.ndarray:
        view = self._views.get(person_dy)
        if view is None:
            h = self.height + 2 * MARGIN
            rows = slice(MARGIN - person_dy, MARGIN - person_dy + h)
            view = np.where(self._mask[rows], self._person[rows], self._background)
            self._views[person_dy] = view
        return view

    def _encode(self, person_dy: int, shake_dx: int, shake_dy: int) -> bytes:
        frame = self._view(person_dy)[
            MARGIN + shake_dy : MARGIN + shake_dy + self.height,
            MARGIN + shake_dx : MARGIN + shake_dx + self.width,
        ]
        out = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(frame)).save(out, "JPEG", quality=self.quality)
        return out.getvalue()
