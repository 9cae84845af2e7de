"""Compare the recorded logs of two run folders trees bit for bit (refactor check).

    python scripts/compare_logs.py /tmp/base /tmp/after

For every <name>/log.npz under the first folder, the same file under the second must hold the same
arrays (qpos, pos_sp, ... every array both logs have), exactly equal. Prints one line per run and the
largest difference where they differ; exit status 1 if any differ or are missing.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def compare(a: Path, b: Path) -> list[str]:
    """Names of the arrays that differ between log files a and b (missing ones included)."""
    la, lb = np.load(a), np.load(b)
    bad = []
    for k in la.files:
        if k not in lb.files:
            bad.append(f"{k} (missing)")
        elif la[k].shape != lb[k].shape or not np.array_equal(la[k], lb[k], equal_nan=True):
            d = "shape" if la[k].shape != lb[k].shape else f"max |d| {np.nanmax(np.abs(la[k] - lb[k])):.3g}"
            bad.append(f"{k} ({d})")
    return bad


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    base, other = Path(argv[0]), Path(argv[1])
    logs = sorted(base.glob("*/log.npz"))
    if not logs:
        print(f"no */log.npz under {base}")
        return 1
    ok = True
    for f in logs:
        g = other / f.parent.name / "log.npz"
        if not g.exists():
            print(f"{f.parent.name}: MISSING in {other}")
            ok = False
            continue
        bad = compare(f, g)
        ok &= not bad
        print(f"{f.parent.name}: " + ("identical" if not bad else "DIFFERS: " + ", ".join(bad)))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
