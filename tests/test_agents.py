"""agents/: the math by hand (GAE with a termination and a truncation, TD targets), learning on a tiny
point mass, the replay ring, target smoothing, checkpoints and determinism. CPU only, no pybullet."""

import io

import numpy as np
import pytest
import torch

from agents import PPO, TD3, PPOConfig, TD3Config
from agents.ppo import gae
from agents.td3 import ReplayBuffer

torch.set_num_threads(1)


class PointMass:
    """A batch of 1-D point masses: x ∈ [-1, 1], x ← clip(x + 0.2·a), reward −|x|, cut at 20 steps.
    Reaching the origin takes ≤ 5 steps, so the best return is about −0.6; standing still gives −10."""

    horizon = 20

    def __init__(self, num_envs: int, seed: int):
        self.num_envs, self.rng = num_envs, np.random.default_rng(seed)

    def reset(self) -> np.ndarray:
        self.x, self.t = self.rng.uniform(-1, 1, self.num_envs).astype(np.float32), 0
        return self.x[:, None].copy()

    def step(self, action: np.ndarray):
        self.x, self.t = np.clip(self.x + 0.2 * action[:, 0], -1, 1), self.t + 1
        truncated = np.full(self.num_envs, self.t == self.horizon)
        return self.x[:, None].copy(), -np.abs(self.x), np.zeros(self.num_envs, bool), truncated


def average_return(policy, episodes: int = 200, seed: int = 123) -> float:
    env, total = PointMass(episodes, seed), np.zeros(episodes)
    obs = env.reset()
    for _ in range(env.horizon):
        obs, reward, _, _ = env.step(policy(obs))
        total += reward
    return float(total.mean())


def train(agent, num_envs: int, env_steps: int, lam: float = 0.0, g_fn=None, seed: int = 1, on_step=None):
    """The training loop of gspd.py in miniature; g_fn(obs) gives the window product (0 by default)."""
    env = PointMass(num_envs, seed)
    obs = env.reset()
    for step in range(env_steps):
        action = agent.act(obs)
        next_obs, reward, terminated, truncated = env.step(action)
        g = np.zeros(num_envs, np.float32) if g_fn is None else g_fn(next_obs)
        agent.store(obs, action, reward, g, terminated, truncated, next_obs)
        if agent.ready():
            agent.update(lam)
        obs = env.reset() if truncated[0] else next_obs  # obs = next_obs, except across a reset
        if on_step is not None:
            on_step(step, obs)
    return obs


def params(agent) -> list[torch.Tensor]:
    return [p.detach().clone() for p in agent.actor.parameters()] + \
           [p.detach().clone() for p in agent.critic.parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b))


SMALL_PPO = PPOConfig(rollout_steps=40)
SMALL_TD3 = TD3Config(hidden=64, batch_size=64, warmup_steps=400, buffer_size=10_000)


# ---- GAE ---------------------------------------------------------------------------------------

def test_gae_bootstraps_at_truncation_and_stops_at_termination():
    # One env, 5 steps: terminated at t = 1, truncated by the time limit at t = 4; γ = λ = 0.5.
    col = lambda *xs: torch.tensor(xs, dtype=torch.float32)[:, None]
    rewards = col(1, 1, 1, 1, 1)
    values = col(1, 2, 3, 4, 5)             # V(s_t)
    next_values = col(2, 9, 4, 5, 6)        # V(s'_t): 9 is a terminal obs (must be ignored), 6 the final obs
    terminated = torch.tensor([0, 1, 0, 0, 0], dtype=torch.bool)[:, None]
    truncated = torch.tensor([0, 0, 0, 0, 1], dtype=torch.bool)[:, None]
    # δ = [1 + .5·2 − 1, 1 − 2, 1 + .5·4 − 3, 1 + .5·5 − 4, 1 + .5·6 − 5] = [1, −1, 0, −.5, −1], γλ = .25
    # Â_4 = −1, Â_3 = −.5 + .25·(−1), Â_2 = 0 + .25·Â_3, Â_1 = −1 (trace cut), Â_0 = 1 + .25·Â_1
    expected = col(0.75, -1, -0.1875, -0.75, -1)
    assert torch.allclose(gae(rewards, values, next_values, terminated, truncated, 0.5, 0.5), expected)

    # Treating the time limit as a termination (CleanRL) drops the bootstrap .5·6 from δ_4 = −4.
    no_trunc = torch.zeros_like(truncated)
    as_termination = gae(rewards, values, next_values, terminated | truncated, no_trunc, 0.5, 0.5)
    assert torch.allclose(as_termination, col(0.75, -1, -0.375, -1.5, -4))


# ---- learning ------------------------------------------------------------------------------------

def baselines() -> tuple[float, float]:
    rng = np.random.default_rng(0)
    random = average_return(lambda obs: rng.uniform(-1, 1, obs.shape).astype(np.float32))
    still = average_return(lambda obs: np.zeros_like(obs))
    best = average_return(lambda obs: np.clip(-obs / 0.2, -1, 1))
    return max(random, still), best


@pytest.mark.parametrize("make, num_envs, env_steps", [
    (lambda: PPO(1, 1, 16, SMALL_PPO, seed=0), 16, 10 * 40),  # 10 updates, 6 400 transitions
    (lambda: TD3(1, 1, 8, SMALL_TD3, seed=0), 8, 150),        # 1 200 transitions, 800 gradient steps
], ids=["ppo", "td3"])
def test_agent_learns_point_mass(make, num_envs, env_steps):
    agent = make()
    train(agent, num_envs, env_steps)
    trained = average_return(lambda obs: agent.act(obs, deterministic=True))
    no_skill, best = baselines()  # about −10 (standing still beats uniform noise) and −0.6
    assert trained > no_skill + 0.6 * (best - no_skill), (trained, no_skill, best)


# ---- λ is applied at update time -------------------------------------------------------------------

def g_near_origin(obs: np.ndarray) -> np.ndarray:
    return (np.abs(obs[:, 0]) < 0.3).astype(np.float32)


@pytest.mark.parametrize("make, env_steps", [
    (lambda: PPO(1, 1, 4, SMALL_PPO, seed=0), 40),
    (lambda: TD3(1, 1, 4, SMALL_TD3, seed=0), 110),
], ids=["ppo", "td3"])
def test_lam_passed_to_update_changes_training(make, env_steps):
    runs = {}
    for lam, g_fn in ((0.0, g_near_origin), (5.0, g_near_origin), (0.0, None), (5.0, None)):
        agent = make()
        train(agent, 4, env_steps, lam=lam, g_fn=g_fn)
        runs[lam, g_fn is None] = params(agent)
    assert not same(runs[0.0, False], runs[5.0, False])  # λ reaches the targets ...
    assert same(runs[0.0, True], runs[5.0, True])        # ... and only through g (here g ≡ 0)


def test_td3_target_is_reward_plus_lam_g_at_update_time():
    agent = TD3(3, 2, 1, TD3Config(hidden=16, policy_noise=0.0), seed=0)
    rewards, g = torch.tensor([1.0, 2.0, 3.0]), torch.tensor([1.0, 0.0, 1.0])
    terminated, next_obs = torch.tensor([0.0, 0.0, 1.0]), torch.randn(3, 3)
    y0 = agent.td_target(rewards, g, terminated, next_obs, lam=0.0)
    y7 = agent.td_target(rewards, g, terminated, next_obs, lam=7.0)
    assert torch.allclose(y7 - y0, 7.0 * g)
    assert y0[2] == rewards[2]  # a termination drops the bootstrap


# ---- TD3 pieces -----------------------------------------------------------------------------------

def test_replay_wraps_around():
    buf = ReplayBuffer(5, obs_dim=1, act_dim=1)
    for k in range(3):  # three batches of two envs: values 0..5 into 5 slots
        rows = np.array([[2 * k], [2 * k + 1]], np.float32)
        buf.add(rows, rows, rows[:, 0], rows[:, 0], np.zeros(2, bool), rows + 10)
    assert (buf.ptr, buf.size) == (1, 5)
    assert buf.obs[:, 0].tolist() == [5, 1, 2, 3, 4]  # 5 overwrote 0, the oldest
    assert buf.next_obs[:, 0].tolist() == [15, 11, 12, 13, 14]
    copy = ReplayBuffer(5, 1, 1)
    copy.load_state_dict(buf.state_dict())
    assert np.array_equal(copy.obs, buf.obs) and (copy.ptr, copy.size) == (1, 5)


def test_smoothed_target_actions_stay_in_bounds():
    agent = TD3(3, 2, 1, TD3Config(hidden=16, policy_noise=1.0, noise_clip=0.5), seed=0)
    with torch.no_grad():  # saturate the target actor: μ'(s') ≈ (+1, −1) everywhere
        agent.actor_target[0][-1].bias.copy_(torch.tensor([20.0, -20.0]))
    actions = agent.target_actions(torch.randn(4096, 3))
    assert actions.abs().max() <= 1.0
    assert (actions[:, 0] == 1.0).any() and (actions[:, 0] >= 0.5 - 1e-6).all()  # noise clipped at ±0.5


# ---- checkpoints and determinism --------------------------------------------------------------------

@pytest.mark.parametrize("make, env_steps", [
    (lambda seed: PPO(1, 1, 4, SMALL_PPO, seed=seed), 100),   # checkpoint inside the third rollout
    (lambda seed: TD3(1, 1, 4, SMALL_TD3, seed=seed), 130),   # past warm-up, replay partly filled
], ids=["ppo", "td3"])
def test_state_dict_round_trip_continues_identically(make, env_steps):
    agent = make(0)
    last_obs = train(agent, 4, env_steps, lam=1.0, g_fn=g_near_origin)
    file = io.BytesIO()
    torch.save(agent.state_dict(), file)  # through a file, as gspd.py checkpoints
    file.seek(0)
    resumed = make(seed=99)  # different seed: everything must come from the checkpoint
    resumed.load_state_dict(torch.load(file))  # weights_only=True, torch's default

    def continue_run(a):
        actions = []
        train(a, 4, 60, lam=1.0, g_fn=g_near_origin, seed=2,
              on_step=lambda step, obs: actions.append(a.act(obs, deterministic=True)))
        return np.stack(actions), params(a)

    assert np.array_equal(agent.act(last_obs, deterministic=True), resumed.act(last_obs, deterministic=True))
    (actions_a, params_a), (actions_b, params_b) = continue_run(agent), continue_run(resumed)
    assert np.array_equal(actions_a, actions_b) and same(params_a, params_b)


@pytest.mark.parametrize("make, env_steps", [
    (lambda seed: PPO(1, 1, 4, SMALL_PPO, seed=seed), 80),
    (lambda seed: TD3(1, 1, 4, SMALL_TD3, seed=seed), 130),
], ids=["ppo", "td3"])
def test_same_seed_same_parameters(make, env_steps):
    runs = []
    for seed in (0, 0, 1):
        agent = make(seed)
        train(agent, 4, env_steps, lam=1.0, g_fn=g_near_origin)
        runs.append(params(agent))
    assert same(runs[0], runs[1]) and not same(runs[0], runs[2])
