"""The generated parts of docs/RESULTS.md: environment, timings, our Table 2 beside the paper's,
the indices beyond the paper. Used by scripts/reproduce_paper.py; pure text from summary rows.

docs/RESULTS.md keeps hand-written prose between generated blocks; `replace_blocks` rewrites only
what lies between `<!-- BEGIN generated:NAME -->` and `<!-- END generated:NAME -->`.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from swarm_mj.campaign.summary import attainment_cell, stat_cell  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# The paper's Table 2 (Han et al. 2026), proposed (improved) / comparison (traditional) method
PAPER = {
    "attainment": ("100 %", "0"),
    "min_obstacle_clearance_m": ("0.6 m", "0.3 m"),
    "min_inter_uav_distance_flight_m": ("1.2 m", "0.2 m"),
    "path_rel_improved": ("1.0 (benchmark)", "1.076 (not trapped in local optimal segment)"),
    "time_to_goal_s": ("15.2 s", "-"),
}
TABLE2 = (  # (label, key, unit); key "attainment" is the proportion
    ("target attainment rate [95 % CI]", "attainment", ""),
    ("mean of min UAV-obstacle distance", "min_obstacle_clearance_m", "m"),
    ("mean of min inter-UAV distance, in flight", "min_inter_uav_distance_flight_m", "m"),
    ("effective path length (relative to improved, same seed)", "path_rel_improved", ""),
    ("average task completion time (reached runs)", "time_to_goal_s", "s"),
)
EXTRA = (
    ("min inter-UAV distance of the start layout (t = 0)", "min_inter_uav_distance_start_m", "m"),
    ("leader path length / straight line", "path_length_ratio", ""),
    ("contacts per run", "contacts", ""),
    ("time below the 1.0 m UAV-UAV safe distance", "time_below_uav_safe_s", "s"),
    ("time below the 0.5 m UAV-obstacle safe distance", "time_below_obstacle_safe_s", "s"),
    ("controller tracking error RMS", "tracking_error_rms_m", "m"),
    ("formation re-form time (runs that broke and re-formed)", "time_to_reform_s", "s"),
    ("jerk integral of the reference, m^2/s^5", "reference_jerk_sq_integral_m2ps5", ""),
    ("rotor energy, ideal induced (swarm)", "rotor_induced_energy_J", "J"),
)
ORDER = [("paper", "improved"), ("paper", "traditional"), ("paper@point", "improved"), ("paper@point", "traditional"),
         ("adapted", "improved"), ("adapted", "traditional"), ("engineered", "improved"),
         ("engineered", "traditional"), ("default", "improved"), ("default", "traditional")]


def environment() -> dict:
    """Machine, load and package versions, for the record."""
    def sh(*cmd: str) -> str:
        try:
            return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=10).stdout.strip()
        except OSError:
            return ""

    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else ""
    mem = next((int(line.split()[1]) / 2**20 for line in Path("/proc/meminfo").read_text().splitlines()
                if line.startswith("MemTotal")), 0.0) if Path("/proc/meminfo").exists() else 0.0
    pkgs = {}
    for name in ("mujoco", "dm-control", "numpy", "scipy", "matplotlib", "tqdm", "distributed"):
        try:
            pkgs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pkgs[name] = "not installed"
    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "commit": sh("git", "rev-parse", "--short", "HEAD") + (" (uncommitted changes)" if sh("git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!docs") else ""),
        "machine": f"{platform.system()} {platform.machine()}, {cpu}, {os.cpu_count()} cores, {mem:.0f} GiB",
        "python": platform.python_version(),
        "packages": pkgs,
    }


def environment_block(env: dict, command: str) -> str:
    pk = ", ".join(f"{k} {v}" for k, v in env["packages"].items())
    return "\n".join([
        f"- command: `{command}`",
        f"- produced: {env['date_utc']}, code at commit {env['commit']}",
        f"- machine: {env['machine']}",
        f"- Python {env['python']}; {pk}",
    ])


def timings_block(timings: dict) -> str:
    rows = ["| sweep | flights flown | wall time | flights / minute | CPU time of the runs (sum) | "
            "load average (1 min) before / after |", "|---|---|---|---|---|---|"]
    for name, t in timings.items():
        rows.append(f"| {name} | {t['ran']} of {t['planned']} | {t['wall_s']:.0f} s | {t['flights_per_min']:.0f} | "
                    f"{t.get('cpu_s', 0):.0f} s | {t['load_before']:.1f} / {t['load_after']:.1f} |")
    return "\n".join(rows)


def _ordered(rows: list[dict], scenario: str) -> list[dict]:
    mine = {(r["variant"], r["planner"]): r for r in rows if r["scenario"] == scenario}
    return [mine[k] for k in ORDER if k in mine]


def _cell(row: dict, key: str, unit: str) -> str:
    return attainment_cell(row) if key == "attainment" else stat_cell(row, key, unit)


def table2_block(rows: list[dict], scenario: str, with_paper: bool) -> str:
    cols = _ordered(rows, scenario)
    heads = (["paper: proposed", "paper: comparison"] if with_paper else []) + \
        [f"ours: {r['variant']}-{r['planner']}" for r in cols]
    out = ["| index | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for label, key, unit in TABLE2:
        paper = list(PAPER[key]) if with_paper else []
        out.append(f"| {label} | " + " | ".join(paper + [_cell(r, key, unit) for r in cols]) + " |")
    out.append("| runs (errors) | " + " | ".join((["30", "30"] if with_paper else [])
                                                   + [f"{r['runs']} ({r['errors']})" for r in cols]) + " |")
    return "\n".join(out)


def extra_block(rows: list[dict], scenario: str) -> str:
    cols = _ordered(rows, scenario)
    heads = [f"{r['variant']}-{r['planner']}" for r in cols]
    out = ["| index | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for label, key, unit in EXTRA:
        out.append(f"| {label} | " + " | ".join(stat_cell(r, key, unit) for r in cols) + " |")
    out.append("| runs with contacts | " + " | ".join(f"{r['runs_with_contacts']}/{r['runs']}" for r in cols) + " |")
    out.append("| end statuses | " + " | ".join(r["statuses"] for r in cols) + " |")
    return "\n".join(out)


def figures_block(figures: list[tuple[str, str]]) -> str:
    return "\n\n".join(f"![{caption}](figures/{name})\n*{caption}*" for name, caption in figures)


def replace_blocks(text: str, blocks: dict[str, str]) -> str:
    """Rewrite each generated block in `text`; append (with its markers) any block not there yet."""
    for name, body in blocks.items():
        begin, end = f"<!-- BEGIN generated:{name} -->", f"<!-- END generated:{name} -->"
        pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
        new = f"{begin}\n{body}\n{end}"
        text = pattern.sub(lambda _m: new, text) if pattern.search(text) else text.rstrip() + f"\n\n{new}\n"
    return text


def save_json(path: Path, obj: object) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n")
