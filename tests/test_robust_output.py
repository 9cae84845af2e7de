"""Output folders: checked before flying (exit 2, one line, nothing written), a full disk mid-write
ends with one line and the earlier run intact, stale staging folders of dead processes are removed."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_mj import cli

from swarm_mj.run import runner
from swarm_mj.run.rundir import remove_stale_stages, staged_output


@pytest.fixture
def no_flight(monkeypatch):
    """The output check must come before the flight: flying here fails the test."""
    def fly(*a, **k):
        raise AssertionError("flew before checking the output folder")

    monkeypatch.setattr(runner, "fly", fly)


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarm-mj: error: "), lines
    return lines[0]


def _mount_tmpfs(where: Path, *options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(options), "tmpfs", str(where)], capture_output=True)
    return r.returncode == 0


@pytest.fixture
def mount(tmp_path):
    mounted: list[Path] = []

    def do(name: str, *options: str) -> Path:
        where = tmp_path / name
        if not _mount_tmpfs(where, *options):
            pytest.skip("cannot mount a tmpfs here (needs root)")
        mounted.append(where)
        return where

    yield do
    for m in mounted:
        subprocess.run(["umount", "-l", str(m)], capture_output=True)


def _run(out, *extra: str) -> int:
    return cli.main(["run", "open_field", "--no-video", "--quiet", "--duration", "0.5", "--out", str(out), *extra])


@pytest.mark.parametrize("out", ["/proc/x", "/sys/x", "/proc/self/x/y"])
def test_system_folders_are_refused_before_flying(no_flight, capsys, out):
    assert _run(out) == 2
    assert out in _one_line(capsys)


def test_the_default_out_folder_is_checked_before_flying(no_flight, capsys, monkeypatch):
    # no --out: runs/<scenario>-... under the current folder; here /proc, where nothing can be made.
    # Every other case here gives --out, so dropping this check survived the fast tests (plant_bugs.py)
    monkeypatch.chdir("/proc")
    assert cli.main(["run", "open_field", "--no-video", "--quiet", "--duration", "0.5"]) == 2
    assert "--out /proc/runs/open_field" in _one_line(capsys)


def test_a_read_only_parent_is_refused_before_flying(no_flight, capsys, mount):
    ro = mount("ro", "ro", "size=64k")
    assert _run(ro / "a" / "run") == 2
    assert "Read-only file system" in _one_line(capsys)


def test_a_file_in_the_way_is_refused(no_flight, capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    assert _run(tmp_path / "f" / "run") == 2
    assert "is a file" in _one_line(capsys)


@pytest.mark.parametrize("name,what", [("a" * 300, "at most 255"), ("b" * 240, "staging folder")])
def test_names_too_long_are_refused_before_flying(no_flight, capsys, tmp_path, name, what):
    assert _run(tmp_path / name) == 2
    assert what in _one_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_an_empty_out_is_refused(no_flight, capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["run", "open_field", "--out", ""])
    assert info.value.code == 2
    assert "--out is empty" in _one_line(capsys)


def test_export_into_an_unwritable_folder_is_refused(capsys):
    assert cli.main(["export", "open_field", "/proc/x/world.xml"]) == 2
    assert "/proc" in _one_line(capsys)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_write_failing_with_enospc_is_one_line_and_keeps_the_earlier_run(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert _run(out) == 1  # 0.5 s: timeout
    before = _snapshot(out)
    capsys.readouterr()

    def full(path, log):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(runner, "save_log", full)
    assert _run(out, "--seed", "1") == 2
    line = _one_line(capsys)
    assert "No space left on device" in line and "nothing was written" in line
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging folder left


@pytest.mark.parametrize("what", ["log", "video"])
def test_a_really_full_disk_is_one_line_and_keeps_the_earlier_run(mount, what):
    disk = mount("disk", "size=2m")
    out = disk / "run"
    env = dict(os.environ, MUJOCO_GL="egl")
    base = [sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--quiet", "--no-plots", "--out", str(out)]
    first = subprocess.run(base + ["--no-video", "--duration", "2"], capture_output=True, text=True, env=env)
    assert first.returncode == 1, first.stderr
    before = _snapshot(out)
    log_size = len(before["log.npz"])
    # fill the disk: the log of a second run (the same flight: the same bytes) fits and its video does
    # not, or (another seed) half of its log fits
    free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
    room = log_size // 2 if what == "log" else log_size + 8192
    (disk / "filler").write_bytes(b"\0" * max(0, free - room))
    extra = ["--no-video", "--seed", "1"] if what == "log" else ["--size", "320x240"]
    r = subprocess.run(base + extra + ["--duration", "2"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], r.stderr
    assert ("video encoder" in lines[0]) == (what == "video"), lines[0]
    assert _snapshot(out) == before
    assert sorted(p.name for p in disk.iterdir()) == ["filler", "run"]


def test_stale_staging_folders_of_dead_processes_are_removed_live_ones_kept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".run.partial-{dead.pid}-abcdefgh"
    (stale / "plots").mkdir(parents=True)
    (stale / "video.mp4").write_bytes(b"partial")
    live = tmp_path / f".other.partial-{os.getppid()}-abcdefgh"  # our parent is alive
    live.mkdir()
    unrelated = tmp_path / ".run.partial-notapid"
    unrelated.mkdir()
    assert remove_stale_stages(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and unrelated.exists()


def test_a_rerun_removes_the_staging_folder_a_killed_run_left(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".run.partial-{dead.pid}-k9k9k9k9"
    stale.mkdir()
    (stale / "log.npz").write_bytes(b"half")
    assert _run(tmp_path / "run") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_staging_names_carry_the_pid_and_vanish_on_an_exception(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with staged_output(tmp_path / "run") as stage:
            assert stage.name.startswith(f".run.partial-{os.getpid()}-")
            (stage / "metrics.json").write_text(json.dumps({}))
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
