"""What the run plots mark beyond their lines: every contact (a cross and its geoms), values clipped
off the top of an axis, and the formation's break and re-form.

Contacts are (t s, geom a, geom b) as in metrics.json's contact_events (`uav2/rotor_fl`, `obstacle_01`,
`ground`). Each gets a black, white-edged cross (no UAV's colour, no threshold's) at the UAV's point
of the plot at that time; the first contact of each geom pair (up to `MAX_NOTES` of them) also gets its time and geoms
written beside it, and the legend says how many there were. `place_notes` (once the axes' limits are
final) turns each note toward the inside of its axes: a contact at the run's last sample, on the
right edge, had its note over the legend beside the axes.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from swarm_mj.model.palette import CONTACT_COLOR

Contact = tuple[float, str, str]
MAX_NOTES = 3
# not clipped: a flight that stops at its first contact ends there, on the axes' right edge
CROSS = {"marker": "X", "ms": 13, "mfc": CONTACT_COLOR, "mec": "white", "mew": 1.3, "ls": "none", "zorder": 7,
         "clip_on": False}
NOTE_GID = "contact_note"
_NOTE_STEP_PT = (14.0, 18.0)  # points: the first note's offset from its cross, and the spacing of the next
_UAV = re.compile(r"^uav(\d+)\b")


def contact_uavs(c: Contact) -> list[int]:
    """0-based UAV indices of the contact's geoms (one for an obstacle or the ground, two for a pair)."""
    return [int(m.group(1)) - 1 for g in c[1:] if (m := _UAV.match(str(g)))]


def sample_of(t_log: np.ndarray, t: float) -> int:
    """The log sample nearest to time t (t_log: the plotted times, s)."""
    return int(np.clip(np.searchsorted(t_log, t), 0, len(t_log) - 1)) if len(t_log) else 0


def mark_contacts(ax, contacts: Sequence[Contact], xy: Sequence[tuple[float, float]]) -> None:
    """Crosses at `xy` (one point per contact), the first contact of each geom pair (up to MAX_NOTES)
    annotated with its time and geoms, one legend entry for all."""
    if not contacts:
        return
    pts = np.asarray(xy, float).reshape(-1, 2)
    first = contacts[0]
    more = f"; {len(contacts)} in all" if len(contacts) > 1 else ""
    ax.plot(pts[:, 0], pts[:, 1], **CROSS, label=f"contact at {first[0]:.2f} s{more}", gid="contact_marker")
    seen: set[tuple[str, str]] = set()
    for (t, a, b), (x, y) in zip(contacts, pts):
        if (a, b) in seen or len(seen) == MAX_NOTES:
            continue
        dx, dy = _NOTE_STEP_PT
        ax.annotate(f"{t:.2f} s: {a} / {b}", (x, y), xytext=(dx, dx + dy * len(seen)), textcoords="offset points",
                    fontsize=8, zorder=8, arrowprops={"arrowstyle": "-", "lw": 0.6, "color": "black"},
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "black", "lw": 0.6}, gid=NOTE_GID)
        seen.add((a, b))


def place_notes(fig) -> None:
    """Turn each contact note toward the inside of its axes (left of a cross in the right half, below
    one in the top half) and shift it inside the axes if it still sticks out. Call it when the axes'
    limits are final (plots._save does)."""
    renderer = fig.canvas.get_renderer()
    to_pt = 72.0 / fig.dpi
    dx, dy = _NOTE_STEP_PT
    for ax in fig.axes:
        notes = [t for t in ax.texts if t.get_gid() == NOTE_GID]
        box = ax.get_window_extent(renderer)
        for k, note in enumerate(notes):
            fx, fy = ax.transAxes.inverted().transform(ax.transData.transform(note.xy))
            sx, sy = (1 if fx < 0.5 else -1), (1 if fy < 0.5 else -1)
            note.set_position((sx * dx, sy * (dx + dy * k)))
            note.set_horizontalalignment("left" if sx > 0 else "right")
            note.set_verticalalignment("bottom" if sy > 0 else "top")
            ext = note.get_window_extent(renderer)
            shift_x = max(0.0, box.x0 - ext.x0) - max(0.0, ext.x1 - box.x1)
            shift_y = max(0.0, box.y0 - ext.y0) - max(0.0, ext.y1 - box.y1)
            if shift_x or shift_y:
                x, y = note.get_position()
                note.set_position((x + shift_x * to_pt, y + shift_y * to_pt))


def clip_top(ax, values: np.ndarray, top: float, what: str) -> np.ndarray:
    """`values` clipped to `top`; if any were above it, a hatched band along the top edge says so."""
    over = np.isfinite(values) & (values > top)
    if over.any():
        ax.axhspan(top, top * 1.06, fc="none", ec="0.55", hatch="///", lw=0, zorder=0,
                   label=f"{what} beyond {top:g} m: drawn on the top edge")
    return np.minimum(values, top)


def mark_formation(ax, t: np.ndarray, worst: np.ndarray) -> None:
    """The break and re-form thresholds of metrics.json (swarm_mj.run.metrics), and its break and re-form
    times (or that the formation never re-formed, and why)."""
    from swarm_mj.run.metrics import FORMATION_BREAK_M, FORMATION_OK_M, formation_events

    ax.axhline(FORMATION_BREAK_M, color="black", ls="--", lw=1.2, label=f"broken above {FORMATION_BREAK_M:g} m",
               gid="formation_break")
    ax.axhline(FORMATION_OK_M, color="black", ls=":", lw=1.4, label=f"re-formed below {FORMATION_OK_M:g} m "
               f"(for good)", gid="formation_ok")
    t_break, t_reform = formation_events(t, worst) if len(t) else (None, None)
    if t_break is None:
        return
    ax.axvline(t_break, color="0.4", ls="--", lw=1.0, label=f"broke at {t_break:.1f} s", gid="formation_break_t")
    if t_reform is not None:
        ax.axvline(t_reform, color="black", ls="-", lw=1.4, label=f"re-formed at {t_reform:.1f} s", gid="formation_reform_t")
    else:
        last = float(t[np.flatnonzero(worst > FORMATION_BREAK_M)[-1]])
        ax.text(0.02, 0.97, f"never re-formed: the worst follower was above {FORMATION_BREAK_M:g} m at {last:.1f} s\n"
                f"and not below {FORMATION_OK_M:g} m after it", transform=ax.transAxes, va="top", fontsize=8,
                bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "black", "lw": 0.6}, gid="never_reformed")
