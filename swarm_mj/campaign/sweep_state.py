"""A sweep folder's state as a contract: what was flown, from which scenario file, by which code.

`DIR/runs.jsonl` holds one JSON record per finished run; each carries the content hash of the
scenario file it flew (`scenario_sha256`, SHA-256 of the file's bytes) and the simulator's version
(`code_version`: the package version, and in a git checkout the commit and a hash of uncommitted
changes to the code). A resume compares every record it would keep with what it would fly now: a
record of another file or another code is *stale*, and the sweep refuses with one line (exit 2)
unless told to fly the stale runs again (`--refly-stale`), so one summary never mixes two maps or
two versions. A record later in the file supersedes an earlier one of the same key.

The files are read strictly: a line that is not a record (not JSON, missing a field every
record has, or a field the summaries read that is not of its type) is damage, refused with the file
and line; only a last line cut short by a crash (no newline at its end) is a run not finished, and
the record file drops it before appending.
`DIR/sweep.json` holds the sweep's settings (`--duration`). `parse_seeds` reads `--seeds` without
expanding it, so a huge range is refused at once.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import subprocess
from pathlib import Path

from swarm_mj.errors import InputError

#: The most seeds one --seeds may name (a run takes seconds: 100 000 of them are days of flying).
MAX_SEEDS = 100_000
MAX_SEED = 2**63 - 1
#: The fields every record has, with their types (the summary reads them all).
RECORD_FIELDS = {"key": str, "scenario": str, "planner": str, "variant": str, "seed": int, "status": str}
#: Fields a record may lack; present, each must be text (or null): the summaries group runs by them.
OPTIONAL_TEXT = ("controller", "airframe", "dynamics", "disturbance", "scenario_sha256", "code_version")
_CODE_DIRS = ("swarm_mj", "controllers", "models")


def scenario_hash(ref: str) -> str:
    """SHA-256 of the scenario file `ref` (a path or a shipped name) names; InputError if unreadable."""
    from swarm_mj.scenario import locate

    path = locate(ref)
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as e:
        raise InputError(f"cannot read the file: {e.strerror or e}", file=path) from None


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """'VERSION' of the installed package, '+gCOMMIT' in a git checkout, '.dHASH' with uncommitted code."""
    from importlib import metadata

    try:
        version = metadata.version("swarm-mj")
    except metadata.PackageNotFoundError:
        version = "unknown"
    root = Path(__file__).resolve().parents[2]
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                                  check=True).stdout

        commit = git("rev-parse", "--short=12", "HEAD").strip()
        diff = git("diff", "HEAD", "--", *_CODE_DIRS)
    except (OSError, subprocess.SubprocessError):
        return version
    dirty = f".d{hashlib.sha256(diff.encode()).hexdigest()[:8]}" if diff else ""
    return f"{version}+g{commit}{dirty}"


# ---------------------------------------------------------------------------------------------
# The record file
def _bad(path: Path, line: int, what: str) -> InputError:
    return InputError(f"line {line}: {what}; the file is damaged (move it away to start this sweep afresh, "
                      "or remove the line to resume)", file=path)


def load_records(path: Path) -> list[dict]:
    """The records of runs.jsonl, the last of each key; InputError naming the line for damage."""
    try:
        if not path.exists():
            return []
        data = path.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read it: {e.strerror or e}", file=path) from None
    lines = data.split(b"\n")  # the last is b"" after a final newline, else a record a crash cut short
    seen: dict[str, dict] = {}
    for i, raw in enumerate(lines[:-1], start=1):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise _bad(path, i, "not a JSON record") from None
        if not isinstance(rec, dict):
            raise _bad(path, i, "not a JSON object")
        for name, kind in RECORD_FIELDS.items():
            if not isinstance(rec.get(name), kind) or isinstance(rec.get(name), bool):
                raise _bad(path, i, f"the record has no {kind.__name__} '{name}'")
        bad = _bad_value(rec)
        if bad:
            raise _bad(path, i, bad)
        seen.pop(rec["key"], None)
        seen[rec["key"]] = rec
    return list(seen.values())


@functools.lru_cache(maxsize=1)
def _numeric_fields() -> frozenset[str]:
    """The fields the summaries average (the indices of the summary; the robustness table's time on the barrier)."""
    from swarm_mj.campaign.summary import INDICES

    return frozenset(name for name, *_ in INDICES) | {"cbf_time_on_barrier_s"}


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _bad_value(rec: dict) -> str:
    """'' if every field the summaries read has a type they can use, else which one has not."""
    for name in _numeric_fields() & rec.keys():
        if rec[name] is not None and not _is_number(rec[name]):
            return f"'{name}' is {type(rec[name]).__name__} {str(rec[name])[:40]!r}, not a number"
    p = rec.get("path_length_m")
    if p is not None and not (isinstance(p, list) and p and all(_is_number(v) for v in p)):
        return f"'path_length_m' is {type(p).__name__} {str(p)[:40]!r}, not a list of numbers (one per UAV)"
    for name in OPTIONAL_TEXT:
        if rec.get(name) is not None and not isinstance(rec[name], str):
            return f"'{name}' is {type(rec[name]).__name__} {str(rec[name])[:40]!r}, not text"
    return ""


class RecordFile:
    """Append-only runs.jsonl: one write, flush and fsync per record. A last line cut short by a crash
    (no newline) is cut off first, so it never sits between two records."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fh = path.open("a+b")
        self.fh.seek(0)
        data = self.fh.read()
        if data and not data.endswith(b"\n"):
            self.fh.truncate(data.rfind(b"\n") + 1)
        self.fh.seek(0, os.SEEK_END)

    def append(self, rec: dict) -> None:
        self.fh.write((json.dumps(rec, separators=(",", ":")) + "\n").encode())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def stale(records: list[dict], items: list) -> list[tuple[dict, str]]:
    """(record, why) for each record of a planned item flown from another scenario file or code."""
    by_key = {it.key: it for it in items}
    out = []
    for r in records:
        it = by_key.get(r["key"])
        if it is None:
            continue
        if r.get("scenario_sha256") != it.scenario_sha256:
            out.append((r, f"scenario {r['scenario']} flown from another file (content hash "
                           f"{str(r.get('scenario_sha256') or 'none')[:12]}, now {it.scenario_sha256[:12]})"))
        elif r.get("code_version") != it.code_version:
            out.append((r, f"flown by another code version ({r.get('code_version') or 'none'}, now {it.code_version})"))
    return out


def refuse_stale(out: Path, bad: list[tuple[dict, str]]) -> InputError:
    return InputError(f"--out {out} holds {len(bad)} run(s) this sweep would not fly as they were: {bad[0][1]}; "
                      "a resume would mix them in one summary (use another --out, or --refly-stale to fly those "
                      "runs again)")


# ---------------------------------------------------------------------------------------------
# sweep.json: the sweep's settings
def read_config(out: Path) -> dict | None:
    cfg = out / "sweep.json"
    try:
        if not cfg.exists():
            return None
        data = json.loads(cfg.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"is damaged ({type(e).__name__}: {e}); move it away to start this sweep afresh",
                         file=cfg) from None
    if not isinstance(data, dict):
        raise InputError("is damaged (not a JSON object); move it away to start this sweep afresh", file=cfg)
    d = data.get("duration_s")
    if d is not None and not _is_number(d):
        raise InputError(f"is damaged ('duration_s' is {type(d).__name__} {str(d)[:40]!r}, not a number of "
                         "seconds); move it away to start this sweep afresh", file=cfg)
    return data


# ---------------------------------------------------------------------------------------------
# --seeds
def parse_seeds(text: str) -> list[int]:
    """'0-29' or '0,3,7' or '0-4,9' -> sorted unique seeds; at most MAX_SEEDS, counted before expanding."""
    spans: list[tuple[int, int]] = []
    try:
        for part in (p.strip() for p in text.split(",")):
            if "-" in part[1:]:
                lo, hi = (int(v) for v in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                spans.append((lo, hi))
            elif part:
                spans.append((int(part), int(part)))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds: expected ranges like 0-29 or 0,3,7, got {text[:80]!r}") from None
    if not spans or min(lo for lo, _ in spans) < 0 or max(hi for _, hi in spans) > MAX_SEED:
        raise argparse.ArgumentTypeError(f"--seeds: expected whole numbers 0..{MAX_SEED}, got {text[:80]!r}")
    if sum(hi - lo + 1 for lo, hi in spans) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(f"--seeds {text[:80]} names more than {MAX_SEEDS:,} seeds (expected at "
                                         "most that many; split the campaign into several sweeps)")
    seeds: set[int] = set()
    for lo, hi in spans:
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)
