"""The `swarm-mj` command: exit statuses, metrics.json contract, bad input refused cleanly."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CONTRACT_KEYS = [
    "scenario", "planner", "seed", "status", "reached_goal", "time_to_goal_s", "contacts", "contact_events",
    "min_obstacle_clearance_m", "min_inter_uav_distance_m", "path_length_m", "path_length_ratio", "max_speed_mps",
    "tracking_error_rms_m", "tracking_error_max_m", "sim_time_s", "wall_time_s",
]


def swarm_mj(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    e = dict(os.environ, MUJOCO_GL="egl")
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True, env=e,
                          timeout=300)


def test_list_names_the_shipped_scenarios():
    r = swarm_mj("list")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert "open_field" in names and "sparse_columns" in names


def test_run_writes_metrics_with_the_contract_keys(tmp_path):
    out = tmp_path / "of"
    r = swarm_mj("run", "open_field", "--no-video", "--no-plots", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert list(m)[: len(CONTRACT_KEYS)] == CONTRACT_KEYS
    assert m["status"] == "reached" and m["reached_goal"] and m["contacts"] == 0
    assert len(m["path_length_m"]) == 5
    assert (out / "log.npz").exists()


def test_export_writes_a_loadable_model(tmp_path):
    import mujoco

    out = tmp_path / "x" / "world.xml"
    r = swarm_mj("export", "sparse_columns", str(out))
    assert r.returncode == 0, r.stderr
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 20 and model.njnt == 5


BAD = {
    "unknown key": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\nspeed = 3\n', "swarm.speed"),
    "negative radius": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n'
                        '[[obstacles]]\nshape = "cylinder"\ncenter = [20, 5]\nradius = -1.0\nheight = 5\n',
                        "obstacles[0].radius"),
    "goal inside obstacle": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [20, 0, 2]\n'
                             '[[obstacles]]\nshape = "cylinder"\ncenter = [20, 0]\nradius = 1.0\nheight = 5\n',
                             "swarm.goal"),
    "wrong length": ('name = "b"\n[swarm]\nstart = [0, 0]\ngoal = [40, 0, 2]\n', "swarm.start"),
    "wind too strong": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n[environment]\nwind_mps = [30, 0, 0]\n',
                        "environment.wind_mps"),
    "unknown environment key": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n[environment]\ngust = 3\n',
                                "environment.gust"),
    "fault on a missing UAV": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n'
                               '[[faults]]\nuav = 9\nrotor = "fl"\nt_s = 1.0\nefficiency = 0.5\n', "faults[0].uav"),
    "fault efficiency": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n'
                         '[[faults]]\nuav = 2\nrotor = "fl"\nt_s = 1.0\nefficiency = 1.5\n', "faults[0].efficiency"),
    "bad planner key": ('name = "b"\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n[planner]\nKK = 3\n', "planner"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_exits_2_with_one_clear_message(tmp_path, case):
    text, key = BAD[case]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = swarm_mj("run", str(f), "--no-video", "--out", str(out))
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert str(f) in lines[0] and key in lines[0]
    assert not out.exists(), "nothing may be written for bad input"


def test_bad_arguments_exit_2():
    assert swarm_mj("run", "open_field", "--planner", "magic").returncode == 2
    assert swarm_mj("run", "no_such_scenario", "--no-video").returncode == 2
    r = swarm_mj("run", "open_field", "--size", "big")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_rendering_impossible_exits_2_but_no_video_runs(tmp_path):
    r = swarm_mj("run", "open_field", "--out", str(tmp_path / "v"), env={"MUJOCO_GL": "nonsense"})
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "MUJOCO_GL" in r.stderr or "install" in r.stderr
    assert not (tmp_path / "v").exists()
    r = swarm_mj("run", "open_field", "--no-video", "--no-plots", "--quiet", "--out", str(tmp_path / "nv"),
                 env={"MUJOCO_GL": "nonsense"})
    assert r.returncode == 0, r.stderr


def test_odd_inputs_are_refused_before_flying(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    latin = tmp_path / "latin1.toml"
    latin.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    cases = [
        (("run", "open_field", "--no-video", "--out", str(afile / "sub")), "is a file"),
        (("run", "open_field", "--no-video", "--out", str(afile)), "not a folder"),
        (("run", str(latin), "--no-video"), "UTF-8"),
        (("run", str(tmp_path), "--no-video"), "directory"),
        (("run", "open_field", "--no-video", "--duration", "1e7"), "--duration"),
        (("run", "open_field", "--no-video", "--duration", "0.001"), "--duration"),
        (("run", "open_field", "--no-video", "--topology", "0,2,1,1,1"), "--topology"),
        (("export", "open_field", str(afile / "w.xml")), "not a folder"),
        (("run", "open_field", "--seed", "-1"), "--seed"),
        (("run", "open_field", "--fps", "0"), "--fps"),
    ]
    for args, words in cases:
        r = swarm_mj(*args)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2, (args, r.stderr)
        assert len(lines) == 1 and "Traceback" not in r.stderr, (args, r.stderr)
        assert words in lines[0], (args, lines[0])


def test_rerun_into_the_same_folder_leaves_no_stale_artefacts(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "video.mp4").write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    r = swarm_mj("run", "open_field", "--no-video", "--no-plots", "--quiet", "--duration", "2", "--out", str(out))
    assert r.returncode == 1  # 2 s is too short to reach: a completed, failed run
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "metrics.json", "notes.txt", "provenance.json",
                                                     "scenario.toml"]
    assert json.loads((out / "metrics.json").read_text())["status"] == "timeout"
    assert oct((out / "metrics.json").stat().st_mode & 0o777) != "0o600"
    assert not list(tmp_path.glob(".run.partial-*"))


def test_full_run_writes_video_and_plots(tmp_path):
    """The main job end to end: a short flight with its MP4 (frame count and size) and the four plots."""
    import imageio_ffmpeg
    import numpy as np

    out = tmp_path / "full"
    r = swarm_mj("run", "open_field", "--duration", "3", "--fps", "10", "--size", "160x120", "--quiet",
                 "--out", str(out))
    assert r.returncode == 1, r.stderr  # 3 s is too short to reach the goal 40 m away
    frames = imageio_ffmpeg.read_frames(str(out / "video.mp4"))
    meta = next(frames)
    video = [np.frombuffer(f, np.uint8).reshape(120, 160, 3) for f in frames]
    assert meta["size"] == (160, 120)
    assert abs(len(video) - 30 - 15) <= 1  # 3 s at 10 fps, then 1.5 s holding the outcome ("timeout")
    assert video[0].std() > 10 and np.abs(video[-1].astype(int) - video[0]).mean() > 1
    for name in ("trajectory.png", "speed.png", "distances.png", "clearance.png", "formation_error.png"):
        assert (out / name).stat().st_size > 10_000, name


def test_export_and_run_refuse_a_bad_planner_key_alike(tmp_path):
    """[planner] is checked when the scenario loads: export refuses what run refuses (exit 2, one line)."""
    scn = tmp_path / "bad.toml"
    scn.write_text('name = "bad"\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [20.0, 0.0, 2.0]\n'
                   '[planner]\nsafety_filtr = false\n')
    for args in (("export", str(scn), str(tmp_path / "w.xml")), ("run", str(scn), "--no-video", "--out",
                                                                 str(tmp_path / "run"))):
        r = swarm_mj(*args)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "bad.toml" in lines[0] and "safety_filtr" in lines[0] and "safety_filter" in lines[0]
    assert not (tmp_path / "w.xml").exists() and not (tmp_path / "run").exists()


def test_run_records_variant_and_switches(tmp_path):
    out = tmp_path / "p"
    r = swarm_mj("run", "open_field", "--variant", "paper", "--duration", "2", "--no-video", "--no-plots",
                 "--quiet", "--out", str(out))
    assert r.returncode in (0, 1), r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["planner"] == "improved" and m["variant"] == "paper"
    sw = m["planner_switches"]
    assert sw["safety_filter"] is False and sw["single_file"] is False and sw["uav_repulsion"] == "paper"
    assert sw["vt_mode"] == "add" and sw["trap_detector"] == "force" and sw["obstacle_margin"] == 0.0
