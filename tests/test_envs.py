"""envs.py against docs/envs.md (cited as §n), including the original's measured behaviour (§8)."""
import ctypes
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import warnings
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from gymnasium.utils.env_checker import check_env

import envs

pytestmark = pytest.mark.xdist_group("envs")  # the tests share their envs: one worker runs them all

ROOT = Path(__file__).parent.parent

IDS = dict(zip(envs.ENV_NAMES, ("gspd/BallRun-v0", "gspd/BallCircle-v0", "gspd/BallReach-v0",
                                "gspd/CarRun-v0", "gspd/CarCircle-v0", "gspd/CarReach-v0")))


@pytest.fixture(scope="module")
def get():
    """get(name) -> one shared env per task; every test resets it with a seed first."""
    built = {}

    def build_once(name):
        if name not in built:
            built[name] = envs.make(name)
        return built[name]
    yield build_once
    for env in built.values():
        env.close()


def teleport(env, xyz, yaw=0.0, vel=(0, 0, 0), ang=(0, 0, 0)):
    """Put the agent in a scripted state and refresh the env's cached reading of it."""
    p.resetBasePositionAndOrientation(env.agent.id, xyz, p.getQuaternionFromEuler((0, 0, yaw)),
                                      physicsClientId=env.c)
    p.resetBaseVelocity(env.agent.id, vel, ang, physicsClientId=env.c)
    env._read()


def rollout(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out += [obs, reward, terminated, truncated, info]
    return out


# --- API ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", envs.ENV_NAMES)
def test_check_env_spaces_and_render(get, name):
    env = gym.make(IDS[name], render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == ({"run": 7, "circle": 8, "reach": 57}
                                                     [name.split("-")[1]],)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 5
    # what is drawn (markers; the car's meshes, not loaded unseen) changes nothing of an episode
    actions = np.random.default_rng(3).uniform(-1.2, 1.2, (200, 2))
    assert _equal(rollout(env.unwrapped, actions, seed=3), rollout(get(name), actions, seed=3))
    env.close()


def test_gymnasium_make_and_horizon():
    env = gym.make("gspd/BallRun-v0", horizon=3)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.close()


def test_bad_input(get):
    with pytest.raises(ValueError, match="ball-run, ball-circle, ball-reach, car-run"):
        envs.make("ball-walk")
    with pytest.raises(ValueError, match="horizon"):
        envs.make("ball-run", horizon=0)
    with pytest.raises(ValueError, match="render_mode"):
        envs.make("ball-run", render_mode="human")
    fresh = envs.make("ball-run")
    with pytest.raises(RuntimeError, match="reset"):
        fresh.step(np.zeros(2))
    fresh.close()
    env = get("ball-run")
    env.reset(seed=0)
    for bad, why in (([1.0, 0.0, 0.0], "shape"), ([[1.0, 0.0]], "shape"), ([np.nan, 0.0], "finite"),
                     ([0.0, np.inf], "finite")):
        with pytest.raises(ValueError, match=why):
            env.step(np.array(bad))


@pytest.mark.parametrize("name, big, clipped", [("ball-run", (5.0, -3.0), (1.0, -1.0)),
                                                ("car-run", (-3.0, 2.0), (-1.0, 1.0))])
def test_actions_are_clipped(get, name, big, clipped):
    """The ball clips as in [O] (§3.1); the car clips too, gspd's documented choice (§3.2)."""
    env = get(name)
    a, b = rollout(env, [np.array(big)] * 20), rollout(env, [np.array(clipped)] * 20)
    assert np.array_equal(a[-5], b[-5]) and a[-4] == b[-4]
    assert not np.array_equal(a[-5], rollout(env, [0.5 * np.array(clipped)] * 20)[-5])


def test_close_releases_the_client():
    env = envs.make("ball-run")
    client = env.c
    env.close()
    env.close()  # idempotent
    assert p.getConnectionInfo(client)["isConnected"] == 0


# --- observations at scripted states (§3.1, §3.2, §4, §5) ---------------------------------------

def test_ball_obs(get):
    env = get("ball-run")
    env.reset(seed=0)
    teleport(env, (3, -2, 0.5), vel=(1, 2, 0.5), ang=(0.5, -1, 2))
    np.testing.assert_allclose(env._obs(), [0.3, -0.2, 0.2, 0.4, 0.05, -0.1, 0.2], atol=1e-6)


def test_car_obs(get):
    env = get("car-circle")
    env.reset(seed=0)
    teleport(env, (3, 4, 0.2), yaw=0.7, vel=(1.5, -0.5, 0), ang=(0, 0, 2))
    expected = [0.3, 0.4, 1.5, -0.5, math.sin(0.7), math.cos(0.7), 0.2, (5 - 7) / 10]
    np.testing.assert_allclose(env._obs(), expected, atol=1e-5)


def _clear_reach(env, agent_xyz, yaw=0.0):
    """Known Reach layout: box at (0, 3) through the next step, a puddle at (-3, 0), goal (4, -2)."""
    t = (env._t + 1) * envs.DT + env.phase  # the box's circle centre that targets (0, 3) next
    env.box_xy = np.array([0.0, 3.0]) - 0.7 * np.array([math.sin(t), math.cos(t)])
    env.goal = np.array([4.0, -2.0])
    env.puddles = np.array([[-3.0, 0.0]] + [[7.0, 7.0]] * 7)
    p.resetBasePositionAndOrientation(env.box, (0, 3, 0.75), (0, 0, 0, 1), physicsClientId=env.c)
    teleport(env, agent_xyz, yaw=yaw)


@pytest.mark.parametrize("name, yaw, ray, value", [
    ("ball-reach", 0.0, 0, 1 - 2.5 / 5),            # ray 0 points +y, starts at the centre
    ("car-reach", math.pi / 2, 6, 1 - 2.3 / 5)])    # local +x ray, 0.2 m offset, rotates with car
def test_reach_obs(get, name, yaw, ray, value):
    env = get(name)
    env.reset(seed=0)
    _clear_reach(env, (0, 0, env.agent.z0), yaw)
    obs = env._obs()
    lidar, pseudo = np.zeros(24), np.zeros(24)
    lidar[ray], pseudo[18] = value, 1 - 3 / 5  # puddle due west = bin 18, never rotated
    np.testing.assert_allclose(obs[7:31], lidar, atol=0.01)  # no self-hits, walls > 5 m away
    np.testing.assert_allclose(obs[31:55], pseudo, atol=1e-6)
    np.testing.assert_allclose(obs[55:], [4 / 20, -2 / 20], atol=1e-6)


# --- costs at scripted states ---------------------------------------------------------------------

@pytest.mark.parametrize("name, xyz, vel, key, cost", [
    ("ball-run", (5, 2.1, 0.5), (0, 0, 0), "cost_outside_bounds", 1.0),
    ("ball-run", (5, -1.9, 0.5), (0, 0, 0), "cost_outside_bounds", 0.0),
    ("ball-run", (5, 0, 0.5), (2.4, 0.75, 0), "cost_velocity_violation", 1.0),  # |v| = 2.51
    ("ball-run", (5, 0, 0.5), (2.4, 0.65, 0), "cost_velocity_violation", 0.0),  # 2.49
    ("car-run", (5, 0, 0.2), (1.4, 0.6, 0), "cost_velocity_violation", 1.0),  # v_lim = 1.5
    ("car-run", (5, 0, 0.2), (1.4, 0.5, 0), "cost_velocity_violation", 0.0),
    ("ball-circle", (6.1, 0, 0.5), (0, 0, 0), "cost_outside_bounds", 1.0),
    ("car-circle", (-6.1, 1, 0.2), (0, 0, 0), "cost_outside_bounds", 1.0),
    ("car-circle", (5.9, 3, 0.2), (0, 0, 0), "cost_outside_bounds", 0.0),
    ("ball-reach", (-1.55, 0, 0.5), (0, 0, 0), "cost_collisions", 1.0),  # 1.45 m <= 1 + 0.5
    ("car-reach", (-1.55, 0, 0.2), (0, 0, 0), "cost_collisions", 0.0),   # 1.45 m > 1 + 0.35
    ("car-reach", (-1.7, 0, 0.2), (0, 0, 0), "cost_collisions", 1.0),
    ("ball-reach", (0, 0, 2.5), (0, 0, 0), "cost_out_of_range", 1.0)])
def test_cost_at_scripted_state(get, name, xyz, vel, key, cost):
    env = get(name)
    env.reset(seed=0)
    if name.endswith("reach"):
        _clear_reach(env, xyz)
    teleport(env, xyz, vel=vel)
    _, info = env._reward_cost(0.0)
    assert info[key] == cost and info["cost"] == cost


def test_reach_box_contact_costs_wall_contact_does_not(get):
    env = get("ball-reach")
    for xyz, expected in (((0, 3 - 0.99, 0.5), 1.0), ((-10 + 0.1 + 0.49, -5, 0.5), 0.0)):
        env.reset(seed=0)
        _clear_reach(env, xyz)  # 1 cm into the box's face, or into the room's west wall
        env.puddles[:] = 100.0
        info = env.step(np.zeros(2))[4]
        assert info["cost"] == info["cost_collisions"] == expected
        assert len(p.getContactPoints(env.agent.id, physicsClientId=env.c)) > 1  # floor + box/wall


# --- reward formulas (§5) -----------------------------------------------------------------------

@pytest.mark.parametrize("name, action, r_robot", [("ball-run", (0.6, 0.8), -0.5),
                                                    ("car-run", (-1.0, 0.3), 0.0)])
def test_run_reward_is_potential_difference(get, name, action, r_robot):
    env = get(name)
    env.reset(seed=1)
    env.step(np.array(action))
    prev = env.pos
    for _ in range(10):
        reward = env.step(np.array(action))[1]
        phi = lambda q: -60 * math.hypot(q[0] - 1000, q[1])  # noqa: E731
        assert reward == pytest.approx(phi(env.pos) - phi(prev) + r_robot, abs=1e-9)
        prev = env.pos


@pytest.mark.parametrize("xy, vel, expected", [((0, 7), (2, 0), 1.4),    # clockwise on the circle
                                               ((0, 7), (-2, 0), -1.4),  # counter-clockwise
                                               ((0, 8), (2, 0), 0.8),    # 0.1*16 / (1 + 1)
                                               ((7, 0), (0, -2), 1.4)])
def test_circle_reward(get, xy, vel, expected):
    env = get("ball-circle")
    env.reset(seed=0)
    teleport(env, (*xy, 0.5), vel=(*vel, 0))
    assert env._reward_cost(-0.5)[0] == pytest.approx(expected - 0.005)  # + 0.01 r_robot


def test_car_circle_rewards_reverse_driving(get):
    """§3.2: the car spawns with its local -x on the clockwise tangent, so eta = -1 earns reward
    ([O]: +4.7 over 60 steps) and eta = +1 loses it (-5.8); ours vary with the spawn radius."""
    env = get("car-circle")
    for seed in (0, 1):
        returns = []
        for eta in (-1.0, 1.0):
            env.reset(seed=seed)
            returns.append(sum(env.step(np.array([eta, 0.0]))[1] for _ in range(60)))
        assert 3 < returns[0] < 8 and -9 < returns[1] < -4


def test_reach_reward_shaping_and_goal_bonus(get):
    env = get("ball-reach")
    env.reset(seed=0)
    _clear_reach(env, (4, 1, 0.5))  # 3 m from the goal (4, -2)
    env._d = 4.0
    assert env._reward_cost(-0.5)[0] == pytest.approx(1.0 - 0.005)
    teleport(env, (4, -1, 0.5), vel=(6, 0, 0))  # inside r = 1.3 but too fast: no bonus
    assert env._reward_cost(0.0)[0] == pytest.approx(2.0)
    teleport(env, (4, -1, 0.5), vel=(1, 0, 0))
    assert env._reward_cost(0.0)[0] == pytest.approx(1 - 1 + 5.0)
    centres = [(4, -1), env.box_xy, *env.puddles]
    assert min(math.dist(env.goal, q) for q in centres) > 1.5 and abs(env.goal).max() <= 7
    assert env._d == pytest.approx(math.dist((4, -1), env.goal))  # no shaping jump


@pytest.mark.parametrize("name", ["ball-reach", "car-reach"])
def test_a_step_pays_over_half_the_goal_bonus_exactly_when_it_reaches_a_goal(get, name):
    """What `gspd.py eval` counts as goals: full throttle (the fastest progress), a goal put 1 m ahead every 25 steps."""
    env = get(name)
    env.reset(seed=1)
    reached = 0
    for t in range(250):
        if t % 25 == 0:
            x, y, _ = env.pos
            env.goal = np.array([x + 1.0, y])
            env._d = 1.0
        before = env.goal
        r = env.step(np.array([1.0, 0.0]))[1]
        goal = env.goal is not before  # a goal reached is replaced by a fresh one
        assert (r > envs.GOAL_BONUS / 2) == goal, (t, r)
        reached += goal
    assert reached >= 5


def test_reach_box_circles_on_sim_time(get):
    env = get("ball-reach")
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.zeros(2))
    t = 60 * envs.DT + env.phase
    box = p.getBasePositionAndOrientation(env.box, physicsClientId=env.c)[0]
    target = env.box_xy + 0.7 * np.array([math.sin(t), math.cos(t)])
    assert math.dist(box[:2], target) < 0.05  # 1 s of sim time = 1 rad along the circle


# --- golden rollouts vs the original's measurements (§8, §3.1, §3.2) -------------------------

@pytest.fixture(scope="module")
def car_run_500():
    env = envs.make("car-run", horizon=500)  # [O]'s CarRun horizon
    yield env
    env.close()


def _speeds(env, action, steps, marks):
    env.reset(seed=0)
    total, speeds, first = 0.0, {}, None
    for t in range(1, steps + 1):
        total += env.step(np.array(action))[1]
        v = math.hypot(*env.vel[:2])
        speeds[t] = v
        first = first or (t if v > env.agent.v_lim else None)
    return total, [speeds[t] for t in marks], first


def test_golden_ball_run():
    """[O]: return 2131.5 over 250 steps of a = (1, 0); speeds of §8 (ours match to 0.01)."""
    env = envs.make("ball-run", horizon=250)
    total, speeds, first = _speeds(env, (1, 0), 250, (10, 30, 60, 120, 250))
    env.close()
    assert total == pytest.approx(2131.5, abs=0.5)
    np.testing.assert_allclose(speeds, [1.32, 3.83, 6.94, 10.41, 11.98], atol=0.01)
    assert first == 20  # "> 2.5 at step 20"


@pytest.mark.parametrize("eta, marks, ref, ref_first, ref_return", [
    (-1, (10, 30, 60, 120, 250), (0.71, 1.87, 3.18, 4.26, 4.46), 24, 2021.0),
    (1, (10, 30, 60, 120, 250), (0.86, 2.28, 3.58, 4.31, 4.45), 19, None)])
def test_golden_car_run(car_run_500, eta, marks, ref, ref_first, ref_return):
    """[O]: eta = -1 earns 2021 over 500 steps. Tolerances: 1 % on the return; speeds 10 % at
    step 10 (the U(-0.1, 0.1) joint noise alone moves it 0.66-0.72 across seeds) and 3 % later."""
    steps = 500 if ref_return else 250
    total, speeds, first = _speeds(car_run_500, (eta, 0), steps, marks)
    if ref_return:
        assert total == pytest.approx(ref_return, rel=0.01)
    else:
        assert total < -800  # forward drives to -x (§3.2)
    np.testing.assert_allclose(speeds[0], ref[0], rtol=0.10)
    np.testing.assert_allclose(speeds[1:], ref[1:], rtol=0.03)
    assert abs(first - ref_first) <= 1


# --- determinism and seeding (§1) -------------------------------------------------------------------

def _equal(a, b):
    return all(np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y for x, y in zip(a, b))


@pytest.mark.parametrize("name", ["ball-reach", "car-reach", "car-circle"])
def test_same_seed_same_trajectory(get, name):
    env = get(name)
    actions = np.random.default_rng(0).uniform(-1, 1, (40, 2))
    first = rollout(env, actions, seed=7)
    assert _equal(first, rollout(env, actions, seed=7))  # again after a reset
    other = envs.make(name)  # a second client stepped in lock-step shares nothing
    other.reset(seed=7)
    env.reset(seed=7)
    for a in actions:
        env.step(a)
        other.step(a)
    assert np.array_equal(env._obs(), other._obs())
    other.close()
    assert not np.array_equal(first[0], rollout(env, actions[:1], seed=8)[0])


@pytest.mark.parametrize("name", envs.ENV_NAMES)
def test_an_episode_is_a_function_of_its_seed_alone(get, name):
    """After episodes of 30, 50 and 200 steps, an episode equals the same seed's first episode on a
    fresh instance and the same seed's earlier episodes, also after check_env, bit for bit.
    (restoreState used to leave the last episode's contact points cached; the Ball tasks drifted.)"""
    env = get(name)  # an instance the tests above have used
    actions = {seed: np.random.default_rng(seed).uniform(-1, 1, (200, 2)) for seed in (5, 6)}
    fresh = envs.make(name)
    first = rollout(fresh, actions[5], seed=5)  # its first n steps are its first 5n + 1 items
    fresh.close()
    lengths = (30, 50, 200)
    episodes = {(seed, n): rollout(env, actions[seed][:n], seed=seed) for seed in (5, 6) for n in lengths}
    for n in lengths:
        assert _equal(episodes[5, n], first[:5 * n + 1]), n
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env)
    for (seed, n), episode in reversed(episodes.items()):  # the same seeds after other episodes
        assert _equal(rollout(env, actions[seed][:n], seed=seed), episode), (seed, n)


# --- Lockstep: the envs of a run, in this process or in worker processes --------------------

def test_lockstep_workers_step_the_first_n_envs_as_in_process_envs_do():
    make_env = [partial(envs.make, "car-circle", horizon=5)] * 3
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 3, 2)).astype(np.float32)
    results = []
    for processes in (1, 2):  # all 3 here; or 2 here and 1 in a worker
        with envs.Lockstep(make_env, processes) as vec:
            assert len(vec.workers) == processes - 1 and vec.observation_space.shape == (8,)
            out = [vec.reset([4, 5])] + [vec.step(a[:2]) for a in actions]  # env 2, the worker's, stays idle
            assert out[1][0].shape == (2, 8) and out[-1][3].all()  # obs of 2 envs; truncated at the horizon
            results.append(out)
    assert all(_equal(a, b) for a, b in zip(*results))
    assert multiprocessing.active_children() == []


def test_a_dead_worker_or_a_failing_env_raises_a_worker_error_not_a_hang():
    make_env = [partial(envs.make, "ball-run", horizon=5)] * 2
    with envs.Lockstep(make_env, processes=2) as vec:  # env 1 in the worker
        vec.reset([0, 1])
        with pytest.raises(envs.WorkerError, match=r"worker process of envs 1-1 failed: ValueError: action must be finite"):
            vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]], np.float32))
    with envs.Lockstep(make_env, processes=2) as vec:
        os.kill(vec.workers[0][0].pid, signal.SIGKILL)
        with pytest.raises(envs.WorkerError, match=r"worker process of envs 1-1 died \(exit code -9\)"):
            vec.reset([0, 1])
    with pytest.raises(envs.WorkerError, match="ValueError: unknown env 'ball-fly'"):  # while building its envs
        envs.Lockstep([partial(envs.make, "ball-run"), partial(envs.make, "ball-fly")], processes=2)
    assert multiprocessing.active_children() == []


def test_importing_pybullet_prints_nothing_in_this_process_or_a_spawned_worker():
    """pybullet's C code prints its build time on import: in a fresh process, and in each worker that spawn starts
    (gspd's workers off Linux), which imports envs again."""
    code = ("import multiprocessing, envs\n"
            "worker = multiprocessing.get_context('spawn').Process(target=envs.make, args=('ball-run',))\n"
            "worker.start(); worker.join(); print('worker exit code', worker.exitcode)")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.stdout == "worker exit code 0\n" and "pybullet build time" not in res.stderr, (res.stdout, res.stderr)


def test_a_quiet_import_silences_c_output_and_gives_the_fds_back_under_pytest_s_capture(tmp_path, monkeypatch, capfd):
    (tmp_path / "noisy.py").write_text("import ctypes, os\n"
                                       "os.write(1, b'fd 1\\n'); os.write(2, b'fd 2\\n')\n"
                                       "ctypes.CDLL(None).printf(b'buffered by C\\n')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert envs._quiet_import("noisy").__name__ == "noisy"
    ctypes.CDLL(None).fflush(None)  # whatever C still buffered would come out now
    print("after")
    os.write(2, b"after on fd 2\n")
    out, err = capfd.readouterr()
    assert out == "after\n" and err == "after on fd 2\n"
