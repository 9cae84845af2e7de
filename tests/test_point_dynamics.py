"""Point-mass dynamics (`--dynamics point`): the paper's setting, its Table 2 pinned, and the contracts.

The paper's Table 2 (Han et al. 2026): improved 100 %, 0.6 m from obstacles, 1.2 m between UAVs,
15.2 s; traditional 0 %, 0.3 m. Point mode, seeds 0-9 of the randomised target_behind_obstacle walls
(the measured 30-map campaign is in docs/RESULTS.md, "the paper's setting").
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarm_mj.controllers.protocols import Setpoints
from swarm_mj.errors import InputError
from swarm_mj.run.runner import fly, metrics_of, prepare

SEEDS = range(10)


def _campaign(planner: str, duration_s: float | None = None) -> list[dict]:
    out = []
    for s in SEEDS:
        p = prepare("target_behind_obstacle", planner=planner, variant="paper", seed=s, dynamics="point",
                    duration_s=duration_s)
        out.append(metrics_of(p, fly(p)))
    return out


@pytest.fixture(scope="module")
def improved() -> list[dict]:
    return _campaign("improved")


@pytest.fixture(scope="module")
def traditional() -> list[dict]:
    return _campaign("traditional", 20.0)  # stalled from ~5 s on: 20 s of it, not the scenario's 60


def test_paper_improved_on_point_masses_reproduces_table2(improved):
    assert [m["status"] for m in improved] == ["reached"] * 10
    assert all(m["virtual_target_events"] > 0 for m in improved)  # the virtual target did the escaping
    assert all(m["contacts"] == 0 and m["dynamics"] == "point" for m in improved)
    clear = np.mean([m["min_obstacle_clearance_m"] for m in improved])
    sep = np.mean([m["min_inter_uav_distance_flight_m"] for m in improved])
    t = np.mean([m["time_to_goal_s"] for m in improved])
    assert abs(clear - 0.6) < 0.1, clear  # measured 0.567 m over 30 maps
    assert abs(sep - 1.2) < 0.1, sep  # 1.21 m
    assert abs(t - 15.2) < 2.5, t  # 13.7 s
    assert max(m["time_within_rotor_radius_s"] for m in improved) == 0.0


def test_paper_traditional_on_point_masses_stalls_at_0_3_m(traditional):
    assert [m["status"] for m in traditional] == ["timeout"] * 10  # stalled in the local minimum, no contact
    clear = np.mean([m["min_obstacle_clearance_m"] for m in traditional])
    assert abs(clear - 0.3) < 0.1, clear  # measured 0.328 m
    # the stall is mostly closer than the X2's 0.358 m rotor tips: a real airframe would have touched the
    # wall (seeds 2 and 6 stall at 0.357 and 0.370 m, just outside)
    assert sum(m["time_within_rotor_radius_s"] > 10.0 for m in traditional) >= 8


class Straight:
    """Every UAV flies +x at 5 m/s, whatever is ahead."""

    def reset(self, pos):
        self.sp = Setpoints.zeros(len(pos))

    def step(self, t, pos, vel):
        self.sp.pos_sp[:] = pos
        self.sp.vel_sp[:] = [5.0, 0.0, 0.0]
        return self.sp


def test_a_point_collides_when_its_centre_enters_an_obstacle():
    p = prepare("target_behind_obstacle", seed=0, dynamics="point")
    p.use_planner(Straight())
    r = fly(p)
    assert r.status == "collision" and r.contacts[0].a.endswith("/centre") and "obstacle" in r.contacts[0].b
    wall = p.layout.field
    assert wall.min_distance(r.log.pos[-1]).min() <= 0.0 < wall.min_distance(r.log.pos[-2]).min() + 0.06
    # the log's qpos: the points' positions with a level attitude, so the renderer draws them
    q = r.log.qpos[-1].reshape(-1, 7)
    assert np.allclose(q[:, :3], r.log.pos[-1]) and np.allclose(np.abs(q[:, 3:]).sum(axis=1) > 0, True)
    assert np.allclose(q[:, 4:6], 0.0)


def test_second_order_point_respects_the_x2s_tilt_limit():
    p = prepare("open_field", planner="improved", variant="paper", seed=0, dynamics="point-accel")
    r = fly(p)
    acc = np.diff(r.log.vel, axis=0) / r.log.dt
    a_xy = np.linalg.norm(acc[..., :2], axis=-1)
    assert r.status == "reached"
    # 40 deg of tilt at a thrust of at most m (g + a_z): g tan(40 deg) = 8.2 m/s^2 in level flight
    a_z = np.abs(acc[..., 2]).max()
    assert a_xy.max() <= np.tan(np.radians(40.0)) * (9.81 + a_z) + 1e-6


@pytest.mark.parametrize("dt", [0.003, 0.0, -0.01, 0.0333])
def test_a_planner_step_that_is_not_whole_physics_steps_is_refused(dt):
    with pytest.raises((InputError,)) as e:
        prepare("open_field", planner_params={"planner_dt": dt})
    assert "planner_dt" in str(e.value)


def test_cli_bad_planner_step_exits_2_writes_nothing(tmp_path, capsys):
    from swarm_mj.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text('name = "s"\nduration_s = 5.0\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [10.0, 0.0, 2.0]\n'
                  '[planner]\nplanner_dt = 0.003\n')
    out = tmp_path / "out"
    assert main(["run", str(sc), "--no-video", "--no-plots", "--out", str(out), "--dynamics", "point"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "planner_dt" in err[0] and not out.exists()


def test_cli_point_run_records_dynamics(tmp_path):
    from swarm_mj.cli import main

    out = tmp_path / "run"
    rc = main(["run", "open_field", "--dynamics", "point", "--variant", "paper", "--no-video", "--no-plots",
               "--quiet", "--out", str(out)])
    m = json.loads((out / "metrics.json").read_text())
    assert rc == 0 and m["dynamics"] == "point" and m["status"] == "reached"
    assert m["planner_switches"]["planner_dt"] == 0.01 and m["rotor_induced_energy_J"] is None


def test_sweep_records_dynamics():
    from swarm_mj.campaign.summary import summarise
    from swarm_mj.campaign.sweep import plan, run_item

    items = plan(["open_field"], [0], ["improved"], ["paper"], dynamics=["point"])
    assert [it.key for it in items] == ["open_field|improved|paper|0|point"]  # rigid keys stay as they were
    rec = run_item(items[0])  # what a sweep's worker returns and runs.jsonl holds
    assert rec["dynamics"] == "point" and rec["status"] == "reached" and rec["variant"] == "paper"
    assert summarise([rec])[0]["variant"] == "paper@point"  # its own row in summary.md


def test_escape_target_leads_out_of_a_concave_arc_on_point_masses():
    """local_minimum's arc on point masses, the adapted variant: the `escape` virtual target points along the
    way to the least-detour free point (set-back included). Purely lateral, it pulled the leader against a
    column of the arc for the whole 60 s (7 VT events, timeout); now every seed of 0-1 leaves and arrives."""
    for s in (0, 1):
        p = prepare("local_minimum", planner="improved", variant="adapted", seed=s, dynamics="point",
                    duration_s=30.0)
        m = metrics_of(p, fly(p))
        assert m["status"] == "reached" and m["contacts"] == 0, (s, m["end_reason"])  # measured 17.9, 18.1 s
        assert m["virtual_target_events"] > 0, s  # the paper's mechanism did it (2 events)
        assert m["min_obstacle_clearance_m"] > 0.45, s  # measured 0.526 m
