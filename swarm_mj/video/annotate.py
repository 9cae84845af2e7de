"""What a video frame says in words: the status line (true at that frame) and the marker legend.

`RunEvents` holds what happened in a run and when (goal reached, contacts, the end); `status_at(t)`
is the status at simulated time t: "flying", then "goal reached at 15.2 s" from the moment the goal
check passed, "contact at 3.41 s: uav2/rotor_fl / obstacle_01" from the first contact on, and
"timeout: goal not reached in 60 s" / "diverged at ..." only at the end. `TextDrawer` draws the line
top left on a box tinted by the kind of status (neutral, good, bad); `Legend` a strip at the bottom
that names the overlay markers. Both are drawn with Pillow once and blended into each frame in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_mj.video.overlays import GOAL_COLOR, HALO_ALPHA, SHADOW_RGBA, SLOT_ALPHA, UAV_COLORS, VT_COLOR, OverlayData
from swarm_mj.names import RunStatus

NEUTRAL, GOOD, BAD = "neutral", "good", "bad"
_TINT = {NEUTRAL: (0, 0, 0), GOOD: (0, 90, 20), BAD: (150, 0, 0)}  # box colour mixed in behind the text
END_EPS_S = 1e-6
GROUND_RGBA = (92, 110, 92, 255)  # about the checker ground's colour, behind the shadow swatch


@dataclass(frozen=True)
class RunEvents:
    """A run's outcome with times (s of simulated time, the log's clock)."""

    status: str  # "reached" | "timeout" | "collision" | "diverged" (the final one)
    end_t: float  # s, when the run ended
    goal_t: float | None = None  # s, when the goal check passed
    contacts: tuple[tuple[float, str, str], ...] = ()  # (t, geom a, geom b), in time order
    reason: str = ""  # the run's end reason (for "diverged")

    @classmethod
    def from_result(cls, result: Any) -> "RunEvents":
        """From a `sim.RunResult`."""
        return cls(result.status, float(result.sim_time_s), result.time_to_goal_s,
                   tuple((c.t, c.a, c.b) for c in result.contacts), getattr(result, "reason", ""))

    @classmethod
    def from_metrics(cls, m: dict) -> "RunEvents":
        """From a run's metrics.json dict (the replay of a run folder)."""
        contacts = tuple((float(c["t"]), str(c["a"]), str(c["b"])) for c in m.get("contact_events", []))
        return cls(str(m["status"]), float(m["sim_time_s"]), m.get("time_to_goal_s"), contacts,
                   str(m.get("end_reason", "")))

    def status_at(self, t: float) -> tuple[str, str]:
        """(text, kind) true at simulated time t; kind is NEUTRAL, GOOD or BAD."""
        hits = [c for c in self.contacts if c[0] <= t + END_EPS_S]
        if hits:
            tc, a, b = hits[0]
            more = f" (+{len(hits) - 1} more)" if len(hits) > 1 else ""
            return f"contact at {tc:.2f} s: {a} / {b}{more}", BAD
        if self.goal_t is not None and t >= self.goal_t - END_EPS_S:
            return f"goal reached at {self.goal_t:.1f} s", GOOD
        if t >= self.end_t - END_EPS_S:
            if self.status == RunStatus.TIMEOUT:
                return f"timeout: goal not reached in {self.end_t:.0f} s", BAD
            if self.status == RunStatus.DIVERGED:
                return f"diverged at {self.end_t:.2f} s", BAD
        return "flying", NEUTRAL


def load_font(size: int):  # -> PIL.ImageFont.FreeTypeFont | ImageFont
    from PIL import ImageFont

    for name in ("DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


class TextDrawer:
    """Draws one line of white text on a darkened (tinted) box in the top-left corner, in place.
    A line wider than the frame is drawn in a smaller font (down to 8 px) so that it fits.

    Each line's glyphs are drawn once (Pillow) into an alpha mask and kept (the last `CACHE` lines:
    the status line changes only every few frames); a frame then costs a few NumPy operations."""

    CACHE = 32

    def __init__(self, height: int) -> None:
        from PIL import Image, ImageDraw

        self.Image, self.ImageDraw = Image, ImageDraw
        self.size = max(10, height // 28)
        self._fonts: dict[int, object] = {}
        self._masks: dict[tuple[str, int], np.ndarray] = {}

    def _font(self, size: int):
        if size not in self._fonts:
            self._fonts[size] = load_font(size)
        return self._fonts[size]

    def fit(self, line: str, width: int) -> tuple[object, int, int, int]:
        """(font, pad, box height, box width) of the largest font (<= the default) that fits `width`."""
        size = self.size
        while True:
            font, pad = self._font(size), max(3, size // 3)
            _, _, right, bottom = font.getbbox(line)
            if int(right) + 2 * pad <= width or size <= 8:
                return font, pad, int(bottom) + 2 * pad, int(right) + 2 * pad
            size -= 1

    def mask(self, line: str, width: int) -> np.ndarray:
        """(box height, box width, 1) uint16: the text's coverage 0..255 on its box, for a frame `width` wide."""
        key = (line, width)
        m = self._masks.get(key)
        if m is None:
            font, pad, bh, bw = self.fit(line, width)
            img = self.Image.new("L", (bw, bh), 0)
            self.ImageDraw.Draw(img).text((pad, pad), line, font=font, fill=255)
            m = np.asarray(img, np.uint16)[..., None]
            if len(self._masks) >= self.CACHE:
                del self._masks[next(iter(self._masks))]  # the oldest
            self._masks[key] = m
        return m

    def __call__(self, frame: np.ndarray, line: str, kind: str = NEUTRAL) -> None:
        h, w = frame.shape[:2]
        a = self.mask(line, w)
        region = frame[:min(h, a.shape[0]), :min(w, a.shape[1])]
        a = a[:region.shape[0], :region.shape[1]]
        region //= 3  # darken behind the text so it reads on sky and ground alike
        region += np.asarray(_TINT[kind], np.uint8) // 3 * 2
        # white text over the box: region + (255 - region) * coverage, rounded
        region += (((255 - region) * a + 127) // 255).astype(np.uint8)


MAX_SWATCHES = 5  # colours shown side by side in one legend swatch (formation slots, paths)


def legend_items(overlay: OverlayData | None, n_uav: int = 5) -> list[tuple[str, str, tuple]]:
    """(shape, label, colours) for each marker kind the overlay draws; colours is a tuple of RGBA
    0-255 tuples, one per swatch drawn: the formation slots and the paths show each follower's (each
    UAV's) colour, as they are drawn, up to MAX_SWATCHES of them."""
    if overlay is None:
        return []

    def rgba(rgb, a=1.0):
        return tuple(int(round(255 * v)) for v in (*rgb, a))

    uavs = [UAV_COLORS[i % len(UAV_COLORS)] for i in range(max(1, n_uav))]
    items = []
    if overlay.goal is not None:
        items.append(("circle", "goal", (rgba(GOAL_COLOR),)))
    if overlay.uav_halo_radius > 0.0:
        items.append(("circle", "UAV (halo)", tuple(rgba(c, 0.35 + HALO_ALPHA) for c in uavs[:MAX_SWATCHES])))
    if overlay.show_slots and n_uav > 1:
        items.append(("circle", "formation slot", tuple(rgba(c, 0.35 + SLOT_ALPHA) for c in uavs[1:1 + MAX_SWATCHES])))
    if overlay.show_virtual_targets:
        items.append(("diamond", "virtual target", (rgba(VT_COLOR),)))
    if overlay.trails:
        items.append(("line", "recent path", tuple(rgba(c) for c in uavs[:MAX_SWATCHES])))
    if overlay.ground_shadows:
        items.append(("disc", "shadow (below UAV)", (rgba(SHADOW_RGBA[:3], 0.85),)))
    return items


def _swatch_width(shape: str, n_colours: int, mark: int) -> int:
    """Pixels of a swatch: one mark, and each further colour half a mark more."""
    return mark + (n_colours - 1) * (mark // 2 + 1) if shape in ("circle", "line") else mark


class Legend:
    """A one-line strip at the bottom left naming the overlay markers; prepared once, blended per frame."""

    def __init__(self, overlay: OverlayData | None, width: int, height: int, n_uav: int = 5) -> None:
        from PIL import Image, ImageDraw

        items = legend_items(overlay, n_uav)
        self.patch = None
        if not items:
            return
        size = max(9, height // 36)
        while True:  # the largest font (down to 7 px) at which the strip fits the frame's width
            font = load_font(size)
            pad, mark = max(2, size // 3), size
            x, widths = pad, [_swatch_width(shape, len(colours), mark) + pad + int(font.getbbox(label)[2]) + 2 * pad
                              for shape, label, colours in items]
            if pad + sum(widths) <= width or size <= 7:
                break
            size -= 1
        bw, bh = min(width, pad + sum(widths)), size + 2 * pad + 2
        img = Image.new("RGBA", (bw, bh), (0, 0, 0, 140))
        draw = ImageDraw.Draw(img)
        cy = bh // 2
        for (shape, label, colours), wdt in zip(items, widths):
            r = mark // 2
            sw = _swatch_width(shape, len(colours), mark)
            if shape == "circle":  # one dot per colour, overlapping a little
                step = (sw - mark) / max(1, len(colours) - 1)
                for k, colour in enumerate(colours):
                    cx = x + r + round(k * step)
                    draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=colour)
            elif shape == "line":  # parallel strokes, one per colour
                step = (sw - mark) / max(1, len(colours) - 1)
                for k, colour in enumerate(colours):
                    cx = x + r + round(k * step)
                    draw.line((cx - r, cy + r // 2, cx + r // 2, cy - r // 2), fill=colour, width=max(2, size // 6))
            elif shape == "diamond":
                cx = x + r
                draw.polygon([(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)], fill=colours[0])
            else:  # disc: a flat ellipse on a patch of ground, as the shadow under a UAV looks
                cx = x + r
                draw.rectangle((cx - r - 2, cy - r, cx + r + 2, cy + r), fill=GROUND_RGBA)
                draw.ellipse((cx - r, cy - r // 2, cx + r, cy + r // 2), fill=colours[0])
            draw.text((x + sw + pad, cy), label, font=font, fill=(255, 255, 255, 255), anchor="lm")
            x += wdt
        a = np.asarray(img, np.uint16)
        self.rgb_a = a[..., :3] * a[..., 3:4]  # premultiplied
        self.inv_a = 255 - a[..., 3:4]
        self.patch = (bh, bw)

    def __call__(self, frame: np.ndarray) -> None:
        if self.patch is None:
            return
        bh, bw = self.patch
        h = frame.shape[0]
        region = frame[h - bh:, :bw]
        region[:] = ((region * self.inv_a + self.rgb_a) // 255).astype(np.uint8)


#: The longest status line a video shows (a contact names two geoms).
_LONGEST_STATUS = "contact at 88.88 s: uav256/rotor_fl / obstacle_999 (+9 more)"


def check_video_size(size: tuple[int, int]) -> None:
    """Refuse (InputError, before any flight) a video size the encoder or the strips cannot take: odd
    sides (H.264 in yuv420p halves both), or a frame whose status line and legend would leave less
    than half of its height to the picture."""
    from swarm_mj.errors import InputError

    w, h = size
    if w % 2 or h % 2:
        raise InputError(f"--size {w}x{h}: the MP4 encoder needs an even width and height (e.g. "
                         f"{w + w % 2}x{h + h % 2})")
    status = TextDrawer(h).fit(_LONGEST_STATUS, w)[2]
    legend = Legend(OverlayData(goal=np.zeros(3)), w, h).patch
    strips = status + (legend[0] if legend else 0)
    if 2 * strips > h:
        raise InputError(f"--size {w}x{h}: the status line and the legend take {strips} px of the {h} px height "
                         f"(expected a height of at least {2 * strips} px, so the picture "
                         "keeps half the frame)")
