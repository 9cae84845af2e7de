"""swarm_mj.campaign.robustness: the robustness table's rows from sweep records (synthetic records, no flight)."""

from __future__ import annotations

import math

from swarm_mj.campaign.robustness import rows, strength_label, to_markdown


def _rec(planner, variant, level, seed, status, contacts=0, clear=1.0):
    return {"scenario": "dense_gap", "planner": planner, "variant": variant, "disturbance": level, "seed": seed,
            "status": status, "contacts": [{}] * contacts, "min_obstacle_clearance_m": clear,
            "min_inter_uav_distance_flight_m": 1.2, "time_to_goal_s": 20.0 if status == "reached" else None}


def test_rows_count_attainment_with_wilson_intervals_in_the_planners_order():
    recs = [_rec("orca", "default", "none", s, "reached") for s in range(30)]
    recs += [_rec("improved+cbf", "paper", "severe", s, "reached" if s < 21 else "timeout") for s in range(30)]
    recs += [_rec("traditional", "paper", "none", s, "collision", contacts=1, clear=0.2) for s in range(30)]
    recs.append(_rec("orca", "default", "none", 99, "error"))  # an error record counts in no cell
    table = rows(recs)
    assert [r["planner"] for r in table] == ["paper-traditional", "paper-improved+cbf", "orca"]
    by = {r["planner"]: r for r in table}
    a = by["paper-improved+cbf"]["attainment"]
    # Wilson's score interval for 21/30 at 95 %, from its formula
    z, n, p = 1.959963984540054, 30, 21 / 30
    centre, half = (p + z * z / (2 * n)) / (1 + z * z / n), z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert (a["k"], a["n"]) == (21, 30) and math.isclose(a["ci_lo"], centre - half, abs_tol=1e-9)
    assert math.isclose(a["ci_hi"], centre + half, abs_tol=1e-9)
    assert by["orca"]["runs"] == 30 and by["orca"]["errors"] == 1 and by["orca"]["attainment"]["ci_lo"] > 0.88
    assert by["paper-traditional"]["contact_runs"] == 30 and by["paper-traditional"]["time_to_goal_s"]["mean"] is None
    md = to_markdown(table)
    assert "| paper-improved+cbf | severe | 21/30 = 70 % [52, 83] |" in md and "(1 errors)" in md


def test_level_labels_carry_the_dryden_intensity():
    assert strength_label("none") == "none"
    assert strength_label("severe") == "severe\n4.5 m/s"  # sigma_u at 2 m (h = 10 ft), docs/baselines.md
