"""Start-up: each command imports only what it uses, and the plot workers draw the in-process PNGs.

Asserts on `sys.modules` of fresh interpreters, never on timings (those are in `swarm-mj bench`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

HEAVY = ("numpy", "mujoco", "dm_control", "matplotlib", "numba", "scipy", "gymnasium", "pettingzoo")
RENDERER = ("swarm_mj.video.render", "swarm_mj.video.overlays", "swarm_mj.video.annotate", "swarm_mj.video.encode", "swarm_mj.video.camera",
            "OpenGL")


def _modules_after(code: str, env: dict | None = None) -> set[str]:
    """The top-level packages and swarm_mj modules a fresh interpreter holds after running `code`
    (also when the code ends the process with os._exit, as `swarm-mj run` does)."""
    probe = ("import json, os, sys\n_exit = os._exit\n"
             "def report(rc=0):\n    print(json.dumps(sorted(sys.modules)), flush=True)\n    _exit(0)\n"
             "os._exit = report\n" + code + "\nreport()\n")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, MUJOCO_GL="egl", **(env or {})))
    assert r.returncode == 0, r.stderr
    names = json.loads(r.stdout.strip().splitlines()[-1])
    return {n.split(".")[0] for n in names} | {n for n in names if n.startswith("swarm_mj.")}


def test_importing_the_package_and_the_command_line_loads_nothing_heavy():
    mods = _modules_after("import swarm_mj, swarm_mj.cli")
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))


def test_help_imports_nothing_heavy():
    """`swarm-mj --help` (each sub-command's options built) loads not even NumPy (0.2 s of its 0.3 s budget)."""
    mods = _modules_after("from swarm_mj.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))


def test_list_imports_no_simulator_and_no_plotting():
    mods = _modules_after("from swarm_mj.cli import main\nmain(['list'])")
    assert not mods & {"mujoco", "dm_control", "matplotlib", "numba"}


def test_run_without_video_leaves_matplotlib_and_the_renderer_to_others(tmp_path):
    """`swarm-mj run --no-video` flies and writes its five PNGs, but its process imports neither
    matplotlib (the plot worker draws) nor any part of the video renderer, and, the second time the
    same world flies, not dm_control either (the model cache)."""
    for k, out in enumerate((tmp_path / "first", tmp_path / "again")):
        code = ("sys.argv = ['swarm-mj', 'run', 'open_field', '--no-video', '--quiet', '--duration', '1', "
                f"'--out', {str(out)!r}]\nfrom swarm_mj.cli import main\nmain()")
        mods = _modules_after(code, env={"XDG_CACHE_HOME": str(tmp_path / "cache")})
        assert "matplotlib" not in mods
        assert not mods & set(RENDERER), sorted(mods & set(RENDERER))
        assert "mujoco" in mods and "numba" in mods  # it did fly, compiled
        assert ("dm_control" in mods) == (k == 0)
        pngs = sorted(p.name for p in out.glob("*.png"))
        assert pngs == ["clearance.png", "distances.png", "formation_error.png", "speed.png", "trajectory.png"]
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []  # no job file left
        assert json.loads((out / "metrics.json").read_text())["status"] == "timeout"  # 1 s does not reach the goal


@pytest.fixture(scope="module")
def short_run():
    from swarm_mj.run import outputs, runner

    prep = runner.prepare("target_behind_obstacle", duration_s=2.0)
    return outputs.plot_kwargs(prep, runner.fly(prep))


def _pixels(folder) -> dict[str, np.ndarray]:
    from PIL import Image

    return {p.name: np.asarray(Image.open(p)) for p in sorted(folder.glob("*.png"))}


def test_the_workers_draw_the_pngs_the_process_draws(short_run, tmp_path):
    from swarm_mj.plot.plot_workers import PlotWorkers
    from swarm_mj.plot.plots import PLOT_NAMES, write_plots

    here, there = tmp_path / "here", tmp_path / "there"
    write_plots(out_dir=here, **short_run)
    there.mkdir()
    with PlotWorkers() as w:
        w.submit(there, short_run)
        paths = w.finish()
    assert sorted(p.name for p in paths) == sorted(PLOT_NAMES)
    a, b = _pixels(here), _pixels(there)
    assert list(a) == list(b) and len(a) == 5
    for name in a:
        assert a[name].shape == b[name].shape and np.array_equal(a[name], b[name]), name
    assert sorted(p.name for p in there.iterdir()) == sorted(PLOT_NAMES)  # the job file is gone


def test_plots_a_dead_worker_left_are_drawn_here(short_run, tmp_path):
    from swarm_mj.plot.plot_workers import PlotWorkers
    from swarm_mj.plot.plots import PLOT_NAMES

    with PlotWorkers() as w:
        for _share, proc in w._workers:
            proc.kill()
            proc.wait()
        w.submit(tmp_path, short_run)
        assert sorted(p.name for p in w.finish()) == sorted(PLOT_NAMES)
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(PLOT_NAMES)


def test_a_worker_that_cannot_write_raises_the_same_oserror_here(short_run, tmp_path):
    from swarm_mj.plot.plot_workers import PlotWorkers

    folder = tmp_path / "stage"
    folder.mkdir()
    (folder / "trajectory.png").mkdir()  # a folder where the PNG goes: IsADirectoryError in the worker
    with PlotWorkers() as w:
        w.submit(folder, short_run)
        with pytest.raises(IsADirectoryError):
            w.finish()


def test_a_compile_is_reported_once_and_a_cached_call_not_at_all(capsys, monkeypatch):
    import numba

    from swarm_mj import jit_notice

    monkeypatch.setattr(jit_notice, "quiet", False)  # whatever ran before in this process

    jit_notice.watch()
    jit_notice.report()  # whatever this test process compiled before
    capsys.readouterr()
    n0, _ = jit_notice.compiled()

    @numba.njit(cache=False)
    def add_one(x):
        return x + 1

    monkeypatch.setattr(jit_notice._watch, "announced", False)  # as in a process that compiled nothing yet
    assert add_one(1) == 2  # compiles: one "numba:compile" event, announced when it starts
    assert capsys.readouterr().err == jit_notice.START_LINE + "\n"
    assert add_one(2) == 3  # already compiled: none
    assert jit_notice.compiled()[0] == n0 + 1
    jit_notice.report()
    err = capsys.readouterr().err
    assert err.startswith("swarm-mj: compiled 1 numba function in ") and err.count("\n") == 1, err
    jit_notice.report()
    assert capsys.readouterr().err == ""

    @numba.njit(cache=False)
    def add_two(x):
        return x + 2

    assert add_two(1) == 3  # a second compile in the same process: no second announcement
    jit_notice.report()
    assert capsys.readouterr().err.startswith("swarm-mj: compiled 1 numba function in ")



def test_the_progress_bar_shows_a_compile_and_leaves_it_out_of_its_clock(capsys, monkeypatch):
    """A first run's bar says the compile is running and how far, and its elapsed time, rate and ETA
    exclude it (the bar once showed an hour's ETA after a first second of tens of seconds of compiling)."""
    import io
    import time

    import numba

    from swarm_mj import jit_notice
    from swarm_mj.run.progress import FlightBar

    monkeypatch.setattr(jit_notice, "quiet", True)  # the notice line is the other test's
    jit_notice.watch()
    monkeypatch.setattr(jit_notice._watch, "seconds", jit_notice._watch.seconds + 5.0)  # compiled before the bar
    out = io.StringIO()
    bar = FlightBar(10.0, "flight", file=out)

    @numba.njit(cache=False)
    def slow_to_compile(x):
        return x * 3

    assert slow_to_compile(2) == 6  # one compile: the bar says so
    assert "compiling numba kernels: " in bar.bar.postfix and " function" in bar.bar.postfix, bar.bar.postfix
    time.sleep(0.4)
    bar._compiled(2, bar.compile_s + 0.4)  # as if a second compile had taken those 0.4 s
    time.sleep(0.3)  # flight time: it stays on the clock
    bar(1.2)  # the flight moves on: the compiles leave the bar's clock, the flight's time does not
    assert bar.done == 1 and bar.bar.n == 1 and not bar.bar.postfix
    assert 0.28 <= bar.bar.format_dict["elapsed"] < 0.5, bar.bar.format_dict["elapsed"]
    bar(0.9)  # time never runs back on the bar
    assert bar.bar.n == 1
    bar.close()
    assert bar._compiled not in jit_notice._listeners

@pytest.mark.slow
def test_warm_flies_every_shipped_scenario_with_each_planner():
    from swarm_mj.controllers.planning.planner_config import KINDS
    from swarm_mj.scenario import list_scenarios

    r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "warm"], capture_output=True, text=True, timeout=900,
                       env=dict(os.environ, MUJOCO_GL="egl"))
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.startswith("  ")]
    assert sorted((row[0], row[1]) for row in rows) == sorted((s.name, k) for s in list_scenarios() for k in KINDS)
    assert all(row[2] in ("reached", "timeout", "collision", "diverged") for row in rows)
    assert r.stdout.splitlines()[-1].startswith(("compiled ", "nothing to compile"))


def test_numba_loads_the_flight_without_scipy_and_still_has_blas_for_np_dot():
    """numba's first load imports no scipy.linalg (swarm_mj/numba_start.py), yet numba still knows
    BLAS is there: a kernel using np.dot compiles through it and gives NumPy's numbers."""
    code = ("from swarm_mj.run import runner\nimport sys\nr = runner.fly(runner.prepare('open_field', duration_s=1.0))\n"
            "assert r.status == 'timeout', r.status\n"
            "assert 'scipy.linalg' not in sys.modules, 'scipy.linalg imported'\n"
            "import numba, numpy as np\nimport numba.np.arraymath as am\nassert am._HAVE_BLAS\n"
            "@numba.njit(cache=False)\ndef mm(a, b):\n    return np.dot(a, b)\n"
            "a = np.arange(12.0).reshape(3, 4)\nassert np.array_equal(mm(a, a.T), a @ a.T)\n"
            "assert 'scipy.linalg.cython_blas' in sys.modules\n")
    mods = _modules_after(code)
    assert "numba" in mods

