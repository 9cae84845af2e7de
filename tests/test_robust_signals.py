"""Ctrl-C (SIGINT to the process group), SIGTERM and kill -9 during the flight and the encoding.

Clean means: exit 128 + the signal, one 'interrupted' line, no traceback, no run folder, no staging
folder, and no ffmpeg left running. A run killed with -9 leaves its staging folder; the next run
beside it removes it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _start(out: Path, *args: str, quiet: bool = True) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--out", str(out), *args]
    cmd += ["--quiet"] if quiet else []
    # a session of its own: its process group is what a terminal's Ctrl-C reaches
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MUJOCO_GL="egl"), start_new_session=True)


def _children(pid: int) -> list[tuple[int, str]]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        comm = stat[stat.index("(") + 1: stat.rindex(")")]
        ppid = int(stat[stat.rindex(")") + 2:].split()[1])
        if ppid == pid:
            out.append((int(d.name), comm))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for_encoder(p: subprocess.Popen, folder: Path, timeout: float = 60.0) -> int:
    """Wait until the run is encoding (its partial MP4 exists); return the ffmpeg pid."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert p.poll() is None, p.communicate()
        if list(folder.glob(".run.partial-*/.video.partial.mp4")):
            enc = [pid for pid, comm in _children(p.pid) if "ffmpeg" in comm]
            if enc:
                return enc[0]
        time.sleep(0.01)
    raise AssertionError("the run never started encoding")


def _assert_clean(p: subprocess.Popen, folder: Path, code: int, name: str, encoder: int | None = None) -> None:
    _, err = p.communicate(timeout=30)
    assert p.returncode == code, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].endswith(f"swarm-mj: interrupted ({name})"), err
    assert list(folder.iterdir()) == [], list(folder.iterdir())
    if encoder is not None:
        t_end = time.monotonic() + 5
        while _alive(encoder) and time.monotonic() < t_end:
            time.sleep(0.05)
        assert not _alive(encoder), "ffmpeg outlived the run"


VIDEO = ("--duration", "6", "--size", "320x240", "--fps", "30")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_the_group_while_encoding_is_a_clean_interrupt(tmp_path, sig):
    p = _start(tmp_path / "run", *VIDEO)
    encoder = _wait_for_encoder(p, tmp_path)
    os.killpg(p.pid, sig)  # what a terminal's Ctrl-C does (SIGINT), or a service manager's stop (SIGTERM)
    _assert_clean(p, tmp_path, 128 + sig, signal.Signals(sig).name, encoder)


@pytest.mark.slow
def test_sigterm_during_the_flight_is_a_clean_interrupt(tmp_path):
    p = _start(tmp_path / "run", "--no-video", "--duration", "600", quiet=False)
    assert p.stderr.read(1)  # the progress bar: the flight has started (600 s take far longer than this test)
    time.sleep(0.5)
    assert p.poll() is None
    p.send_signal(signal.SIGTERM)
    _assert_clean(p, tmp_path, 128 + signal.SIGTERM, "SIGTERM")


@pytest.mark.slow
def test_kill_9_while_encoding_takes_ffmpeg_along_and_the_next_run_cleans_up(tmp_path):
    p = _start(tmp_path / "run", *VIDEO)
    encoder = _wait_for_encoder(p, tmp_path)
    os.kill(p.pid, signal.SIGKILL)
    p.communicate(timeout=30)
    t_end = time.monotonic() + 5
    while _alive(encoder) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not _alive(encoder), "ffmpeg outlived a killed run"
    assert [d.name.split("-")[1] for d in tmp_path.iterdir()] == [str(p.pid)]  # the stale staging folder
    again = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--quiet", "--no-video",
                            "--duration", "0.5", "--out", str(tmp_path / "run")], capture_output=True, text=True,
                           env=dict(os.environ, MUJOCO_GL="egl"))
    assert again.returncode == 1, again.stderr
    assert sorted(d.name for d in tmp_path.iterdir()) == ["run"]


def test_sigint_during_the_flight_in_process_is_exit_130(tmp_path, capsys, monkeypatch):
    """Fast: the same path in-process (KeyboardInterrupt mid-flight) ends with one line and exit 130."""
    from swarm_mj import cli
    from swarm_mj.run import runner

    real = runner.fly

    def interrupted(prep, progress=None, stop_on_contact=True):
        def tick(t):
            raise KeyboardInterrupt

        return real(prep, tick, stop_on_contact)  # the real loop, with a progress hook that is Ctrl-C after 1 s

    monkeypatch.setattr(runner, "fly", interrupted)
    out = tmp_path / "run"
    assert cli.main(["run", "open_field", "--no-video", "--quiet", "--duration", "3", "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip() == "swarm-mj: interrupted (SIGINT)"
    assert list(tmp_path.iterdir()) == []


def test_the_encoder_runs_in_a_session_of_its_own_and_is_killed_on_an_exception(tmp_path):
    """Fast: a terminal's Ctrl-C (to our process group) cannot reach ffmpeg; an exception ends it."""
    import numpy as np

    from swarm_mj.video.encode import Mp4Writer

    with pytest.raises(KeyboardInterrupt):
        with Mp4Writer(tmp_path / "v.mp4", 32, 32, 10) as w:
            w.write(np.zeros((32, 32, 3), np.uint8))
            assert os.getsid(w.pid) == w.pid != os.getsid(0)
            assert os.getpgid(w.pid) != os.getpgid(0)
            raise KeyboardInterrupt
    assert not _alive(w.pid)
    assert list(tmp_path.iterdir()) == []


def test_the_encoder_dies_with_its_parent_even_on_kill_9(tmp_path):
    """Fast: a parent that dies without any clean-up takes its ffmpeg along (PR_SET_PDEATHSIG), even
    when ffmpeg's input stays open (here a forked child holds the pipe, so ffmpeg never sees EOF)."""
    code = ("import os, signal, sys, time, numpy as np\n"
            "from swarm_mj.video.encode import Mp4Writer\n"
            f"w = Mp4Writer({str(tmp_path / 'v.mp4')!r}, 32, 32, 10)\n"
            "w.write(np.zeros((32, 32, 3), np.uint8))\n"
            "holder = os.fork()\n"
            "if holder == 0:  # keeps ffmpeg's stdin open, lets go of ours\n"
            "    null = os.open(os.devnull, os.O_RDWR); os.dup2(null, 1); os.dup2(null, 2)\n"
            "    time.sleep(20); os._exit(0)\n"
            "print(w.pid, holder, flush=True)\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == -signal.SIGKILL, r.stderr
    encoder, holder = (int(v) for v in r.stdout.split())
    try:
        t_end = time.monotonic() + 5
        while _alive(encoder) and time.monotonic() < t_end:
            time.sleep(0.02)
        assert not _alive(encoder), "ffmpeg outlived a killed parent"
    finally:
        os.kill(holder, signal.SIGKILL)
        for pid in (encoder,):
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_a_signal_changed_on_its_way_is_still_the_interrupt(monkeypatch, capsys):
    """Python raises a signal's exception wherever the interpreter is; inside a ctypes call's argument
    conversion (EGL's make_current while a frame renders) it arrives as ctypes.ArgumentError. The
    command then ends as the signal's interrupt (CI saw exit 1 and a traceback instead of 130)."""
    import argparse
    import ctypes

    from swarm_mj import cli

    def fly(args):
        cli._raise_interrupted(signal.SIGINT, None)

    def changed(args):
        try:
            fly(args)
        except KeyboardInterrupt:
            raise ctypes.ArgumentError("argument 1: KeyboardInterrupt: ") from None

    monkeypatch.setattr(cli, "_received", [])
    monkeypatch.setattr(cli, "COMMANDS", [cli.Command(("list",), lambda sub: None, changed)])
    assert cli._dispatch(argparse.Namespace(command="list")) == 128 + signal.SIGINT
    assert capsys.readouterr().err.strip() == "swarm-mj: interrupted (SIGINT)"
    # without a signal, the same error is a bug and keeps its traceback
    monkeypatch.setattr(cli, "_received", [])
    def bug(args):
        raise ctypes.ArgumentError("argument 1: TypeError: wrong type")

    monkeypatch.setattr(cli, "COMMANDS", [cli.Command(("list",), lambda sub: None, bug)])
    with pytest.raises(ctypes.ArgumentError):
        cli._dispatch(argparse.Namespace(command="list"))
