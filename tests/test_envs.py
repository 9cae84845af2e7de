"""The Gymnasium and PettingZoo environments (swarm_mj.envs): the API checkers, exact replay of a
seed, what a command does to the flight, rewards and episode ends with numbers, vectorisation."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import swarm_mj.envs  # noqa: E402
from swarm_mj.envs.observe import neighbour_table  # noqa: E402


def _swarm(**kw):
    return gymnasium.make("swarm_mj/Swarm-v0", **kw)


@pytest.mark.parametrize("kw", [dict(scenario="target_behind_obstacle"), dict(scenario="dense_gap", observation="flat")],
                         ids=["dict", "flat"])
def test_swarm_env_passes_gymnasiums_checker_without_warnings(kw):
    from gymnasium.utils.env_checker import check_env
    env = _swarm(**kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning of the checker fails the test
        check_env(env.unwrapped)
    env.close()


def test_rotor_env_passes_gymnasiums_checker_without_warnings():
    from gymnasium.utils.env_checker import check_env
    env = gymnasium.make("swarm_mj/RotorControl-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_parallel_env_passes_pettingzoos_api_test():
    from pettingzoo.test import parallel_api_test
    env = swarm_mj.envs.parallel_env(scenario="target_behind_obstacle")
    parallel_api_test(env, num_cycles=60)
    assert env.possible_agents == [f"uav{i}" for i in range(1, 6)]


def _episode(env, seed, steps=60):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    out = [obs["own"].copy()]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-3.0, 3.0, (5, 3)).astype(np.float32))
        out.append((obs["own"].copy(), r, info["t"]))
    return out


def test_a_seed_replays_its_episode_bit_for_bit_after_other_seeds():
    """Seed 3 fresh, and seed 3 after seed 1 on the same environment (another world of the randomised
    map, then this one rebuilt): the same observations and rewards, exactly."""
    a = _episode(_swarm(scenario="target_behind_obstacle"), 3)
    env = _swarm(scenario="target_behind_obstacle")
    other = _episode(env, 1)
    b = _episode(env, 3)
    assert not np.array_equal(other[0], a[0])  # another layout
    for x, y in zip(a[1:], b[1:]):
        assert np.array_equal(x[0], y[0]) and x[1] == y[1] and x[2] == y[2]


def test_the_first_observation_is_the_runs_start_for_that_seed():
    from swarm_mj.run.runner import prepare
    env = _swarm(scenario="target_behind_obstacle")
    obs, info = env.reset(seed=2)
    p = prepare("target_behind_obstacle", seed=2)
    assert np.allclose(obs["own"][:, 0:3], p.layout.start_positions, atol=1e-6)
    assert np.allclose(obs["goal"], p.layout.goal_slots - p.layout.start_positions, atol=1e-5)
    assert info["seed"] == 2 and info["status"] == "flying"


def test_a_velocity_command_is_flown_and_rewarded_as_progress():
    """2 m/s toward the goal (+x) for 3 s in open field: from 0.6 s on every UAV flies 2.0 +- 0.25 m/s
    along x (the cascade's velocity loop overshoots by ~10 % and its integrator unwinds over seconds),
    in the last 0.5 s 2.0 +- 0.1 m/s, holding its height to 5 cm; the progress reward adds up to the
    distance flown."""
    env = _swarm(scenario="open_field")
    obs, _ = env.reset(seed=0)
    z0 = obs["own"][:, 2].copy()
    x0 = obs["own"][:, 0].copy()
    cmd = np.tile(np.float32([2.0, 0.0, 0.0]), (5, 1))
    total = 0.0
    for k in range(150):
        obs, r, term, trunc, info = env.step(cmd)
        total += r
        if k >= 30:
            assert np.abs(obs["own"][:, 3] - 2.0).max() < (0.1 if k >= 125 else 0.25), (k, obs["own"][:, 3])
    assert not term and not trunc and info["contacts"] == 0
    assert np.abs(obs["own"][:, 2] - z0).max() < 0.05
    flown = float((obs["own"][:, 0] - x0).sum())
    assert 4 * 5 < flown < 6 * 5  # ~5 m each
    assert abs(total - flown) < 0.05 * flown  # open field: progress only (goal far along +x)


def test_flying_into_the_wall_terminates_on_contact_with_its_penalty():
    env = _swarm(scenario="target_behind_obstacle", duration_s=20.0)
    env.reset(seed=0)
    cmd = np.tile(np.float32([6.0, 0.0, 0.0]), (5, 1))
    rewards = []
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(cmd)
        rewards.append(r)
        if term or trunc:
            break
    assert term and not trunc and info["status"] == "collision" and info["contacts"] >= 1
    assert any("obstacle" in b or "obstacle" in a for a, b in info["new_contacts"])
    assert rewards[-1] < -9.0  # the contact penalty (10 per touch) outweighs one tick of progress
    assert min(rewards[-20:-1]) < 0.12 * 5  # the clearance penalty grew as the wall came near


def test_neighbours_follow_the_information_topology():
    # the paper's tree: UAV1 leads 2 and 3, UAV2 leads 4, UAV3 leads 5 (1-based parents, 0 = leader)
    t = neighbour_table(np.array([0, 1, 1, 2, 3]))
    assert t.tolist() == [[1, 2], [0, 3], [0, 4], [1, -1], [2, -1]]
    env = _swarm(scenario="target_behind_obstacle")
    obs, _ = env.reset(seed=0)
    own, nb = obs["own"], obs["neighbours"]
    assert np.allclose(nb[3, 0, 0:3], own[1, 0:3] - own[3, 0:3], atol=1e-5) and nb[3, 0, 6] == 1.0
    assert np.all(nb[3, 1] == 0.0)  # UAV4 has one neighbour: its parent


def test_parallel_agents_act_alone_and_end_together():
    env = swarm_mj.envs.parallel_env(scenario="open_field")
    obs, infos = env.reset(seed=0)
    x0 = {a: obs[a]["own"][0] for a in env.agents}
    for _ in range(50):  # only uav2 moves: +y at 2 m/s
        obs, rew, terms, truncs, infos = env.step({"uav2": np.float32([0.0, 2.0, 0.0])})
    assert obs["uav2"]["own"][1] > 0.8 + obs["uav1"]["own"][1]
    assert all(abs(obs[a]["own"][0] - x0[a]) < 0.05 for a in env.agents)
    assert rew["uav1"] == pytest.approx(0.0, abs=1e-3) and set(terms.values()) == {False}


def test_rotor_env_hovers_on_hover_thrust_and_falls_on_none():
    env = gymnasium.make("swarm_mj/RotorControl-v0", start_offset_m=0.0)
    obs, _ = env.reset(seed=0)
    hover = np.full(4, env.unwrapped.hover_command, np.float32)
    for _ in range(100):  # 1 s
        obs, r, term, trunc, info = env.step(hover)
    assert np.abs(obs[0:3]).max() < 0.01 and not term  # held to 1 cm
    for k in range(200):
        obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        if term:
            break
    # from 2 m with the rotors spinning down over 30 ms: the ground after ~0.65 s
    assert term and info["status"] == "collision" and 0.55 < info["t"] - 1.0 < 0.85, info
    assert r < -10.0


def test_rgb_array_frames_come_from_the_video_renderer():
    env = _swarm(scenario="target_behind_obstacle", render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    vivid = (frame.max(axis=2).astype(int) - frame.min(axis=2)) > 60  # the UAVs' colours; ground and sky are grey-ish
    assert 20 < vivid.sum() < 0.2 * vivid.size
    env.close()


def test_async_vector_env_runs_one_simulation_per_process():
    envs = gymnasium.make_vec("swarm_mj/Swarm-v0", num_envs=2, vectorization_mode="async", scenario="open_field")
    obs, infos = envs.reset(seed=[0, 1])
    assert obs["own"].shape == (2, 5, 13)
    for _ in range(10):
        obs, r, term, trunc, infos = envs.step(envs.action_space.sample())
    assert r.shape == (2,) and np.all(np.abs(obs["own"][:, :, 2] - 2.0) < 1.0)
    envs.close()


def _rotor_episode(env, seed, steps=100):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(7)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step((env.unwrapped.hover_command + rng.uniform(-0.02, 0.02, 4)).astype(np.float32))
        out += [obs, np.array([r])]
    return np.concatenate([x.ravel() for x in out])


def _parallel_episode(env, seed, steps=40):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(7)
    out = [obs["uav1"]["own"], obs["uav1"]["obstacles"]]
    for _ in range(steps):
        obs, rew, terms, truncs, infos = env.step({a: rng.uniform(-3.0, 3.0, 3).astype(np.float32) for a in env.possible_agents})
        out += [obs["uav3"]["own"], np.array([rew["uav2"]])]
    return np.concatenate([x.ravel() for x in out])


def test_the_rotor_and_parallel_environments_replay_a_seed_bit_for_bit():
    rotor = gymnasium.make("swarm_mj/RotorControl-v0")
    a, other, b = (_rotor_episode(rotor, s) for s in (5, 6, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, other)  # the start offset and yaw are the seed's
    par = swarm_mj.envs.parallel_env(scenario="random_forest")  # a new forest per seed: the world is rebuilt
    a, other, b = (_parallel_episode(par, s) for s in (3, 1, 3))
    assert np.array_equal(a, b) and not np.array_equal(a, other)
    from pettingzoo.test import parallel_seed_test
    parallel_seed_test(lambda: swarm_mj.envs.parallel_env(scenario="open_field"), num_cycles=20)


def test_async_vector_env_replays_its_seeds_as_single_environments():
    """Two processes at seeds 4 and 5 of random_forest (a forest per seed): the same 20 steps twice give
    the same observations and rewards; the second process's first observation is a lone env's at seed 5."""
    envs = gymnasium.make_vec("swarm_mj/Swarm-v0", num_envs=2, vectorization_mode="async", scenario="random_forest")
    runs, first = [], None
    for _ in range(2):
        obs, _ = envs.reset(seed=[4, 5])
        first = {k: v.copy() for k, v in obs.items()}
        rng = np.random.default_rng(2)
        out = [obs["own"], obs["obstacles"]]
        for _ in range(20):
            obs, r, term, trunc, infos = envs.step(rng.uniform(-3.0, 3.0, (2, 5, 3)).astype(np.float32))
            out += [obs["own"], r]
        runs.append(np.concatenate([x.ravel() for x in out]))
    envs.close()
    assert np.array_equal(runs[0], runs[1])
    single, _ = _swarm(scenario="random_forest").reset(seed=5)
    assert all(np.array_equal(first[k][1], single[k]) for k in single)
    assert not np.array_equal(first["obstacles"][0], first["obstacles"][1])  # two forests


def test_the_episode_is_truncated_at_the_time_limit():
    env = _swarm(scenario="open_field", duration_s=1.0)
    env.reset(seed=0)
    for k in range(1, 100):
        obs, r, term, trunc, info = env.step(np.zeros((5, 3), np.float32))
        if term or trunc:
            break
    assert (k, term, trunc, info["status"]) == (50, False, True, "timeout") and info["t"] == pytest.approx(1.0)


def _short(tmp_path, extra=""):
    sc = tmp_path / "short.toml"
    sc.write_text('name = "short"\nduration_s = 10.0\n[swarm]\nstart = [0, 0, 2]\ngoal = [4, 0, 2]\n' + extra)
    return str(sc)


def test_arrival_terminates_with_the_arrival_reward(tmp_path):
    """4 m to the goal, each UAV steered at its own slot (1.5/s of its goal offset, 2 m/s at most): the
    simulator's goal check ends it within 3 s, and the return is the distance flown plus 10 per UAV."""
    env = _swarm(scenario=_short(tmp_path))
    obs, info = env.reset(seed=0)
    assert np.allclose(info["goal_distance_m"], 4.0, atol=1e-6)
    rewards = []
    while True:
        obs, r, term, trunc, info = env.step(np.clip(1.5 * obs["goal"], -2.0, 2.0).astype(np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert term and not trunc and info["status"] == "reached" and 1.0 < info["t"] < 3.0, info
    assert np.all(info["goal_distance_m"] <= 0.5) and info["contacts"] == 0  # the scenario's goal tolerance
    flown = float((4.0 - info["goal_distance_m"]).sum())
    assert rewards[-1] == pytest.approx(50.0, abs=1.0)  # 10 per UAV, and the last tick's progress
    assert sum(rewards) == pytest.approx(flown + 50.0, rel=1e-6)  # progress only: the V holds its spacing


def test_the_crazyflie_in_the_environments(tmp_path):
    """airframe= (or the scenario's [airframe]) flies the Crazyflie: the action bound is its 3 m/s cruise
    cap; in RotorControl-v0 its hover command holds it, and with the rotors off it falls to the ground."""
    assert _swarm(scenario="open_field").action_space.high.max() == 6.0
    for env in (_swarm(scenario="open_field", airframe="crazyflie2"),
                _swarm(scenario=_short(tmp_path, '[airframe]\nmodel = "crazyflie2"\n'))):
        assert env.action_space.high.max() == 3.0 and env.unwrapped.task.prepared.airframe.name == "crazyflie2"
    env = swarm_mj.envs.parallel_env(scenario="open_field", airframe="crazyflie2")
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step({a: np.float32([2.0, 0.0, 0.0]) for a in env.agents})
    assert abs(obs["uav1"]["own"][3] - 2.0) < 0.25  # 1 s of 2 m/s
    se3 = _swarm(scenario="open_field", airframe="crazyflie2", controller="se3")
    se3.reset(seed=0)
    for _ in range(50):
        obs, *_ = se3.step(np.tile(np.float32([2.0, 0.0, 0.0]), (5, 1)))
    assert se3.unwrapped.task.sim.controller_name == "se3" and np.abs(obs["own"][:, 3] - 2.0).max() < 0.25
    rotor = gymnasium.make("swarm_mj/RotorControl-v0", airframe="crazyflie2", start_offset_m=0.0)
    assert rotor.unwrapped.hover_command == pytest.approx(0.027 * 9.81 / 4 / 0.159, rel=1e-3)
    obs, _ = rotor.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = rotor.step(np.full(4, rotor.unwrapped.hover_command, np.float32))
    assert np.abs(obs[0:3]).max() < 0.01 and not term
    for _ in range(200):
        obs, r, term, trunc, info = rotor.step(np.zeros(4, np.float32))
        if term:
            break
    assert term and info["status"] == "collision" and 0.55 < info["t"] - 1.0 < 0.85, info


def test_each_agents_reward_is_the_documented_formula_recomputed_from_its_observation():
    """parallel_env on target_behind_obstacle: all fly +x at 3 m/s into the wall, uav2 first drawn 1 m/s
    toward uav1 (inside L_safe). Each step every agent's reward is, from the observations alone,
    (d before - d after) - sum_j max(0, 1 - |p_i - p_j|) / 1 - max(0, 0.5 - c_i) / 0.5 (docs/envs.md),
    c_i the length of its nearest obstacle row; at the first touch -10 per touch on top."""
    env = swarm_mj.envs.parallel_env(scenario="target_behind_obstacle")
    agents = env.possible_agents

    def read(obs):
        p = np.array([obs[a]["own"][0:3] for a in agents], float)
        d = np.array([np.linalg.norm(obs[a]["goal"].astype(float)) for a in agents])
        c = np.array([np.linalg.norm(obs[a]["obstacles"][0, :3].astype(float)) if obs[a]["obstacles"][0, 3] else np.inf
                      for a in agents])
        return p, d, c

    obs, _ = env.reset(seed=0)
    p, d, c = read(obs)
    worst = sep_most = clr_most = 0.0
    for k in range(1000):
        act = {a: np.float32([3.0, 0.0, 0.0]) for a in agents}
        if k < 40:
            toward = (p[0] - p[1]) * [1.0, 1.0, 0.0]
            act["uav2"] = (act["uav2"] + toward / np.linalg.norm(toward)).astype(np.float32)
        obs, rew, terms, truncs, infos = env.step(act)
        p2, d2, c2 = read(obs)
        gap = np.linalg.norm(p2[:, None] - p2[None], axis=2)
        np.fill_diagonal(gap, np.inf)
        sep, clr = np.maximum(0.0, 1.0 - gap).sum(axis=1), np.maximum(0.0, 0.5 - c2) / 0.5
        got = np.array([rew[a] for a in agents])
        if terms["uav1"] or truncs["uav1"]:
            break
        worst = max(worst, float(np.abs((d - d2) - sep - clr - got).max()))
        sep_most, clr_most = max(sep_most, sep.max()), max(clr_most, clr.max())
        p, d, c = p2, d2, c2
    assert worst < 1e-4, worst  # float32 observations
    assert sep_most > 0.2 and clr_most > 0.3, (sep_most, clr_most)  # both penalties were exercised
    assert infos["uav1"]["status"] == "collision" and 400 < k < 600 and got.min() < -10.0, (k, got)
