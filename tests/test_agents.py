"""agents/: the math by hand (GAE with a termination and a truncation, both critics' advantages, TD targets,
the spread of PPO's ∇V_g estimate), λ reaching only the policy's loss, learning on a tiny point mass, the
replay ring, target smoothing, checkpoints and determinism. CPU only, no pybullet."""

import io
from dataclasses import replace

import numpy as np
import pytest
import torch

from agents import PPO, TD3, PPOConfig, TD3Config
from agents.ppo import RunningMeanStd, combine, discounted_returns, gae, value_loss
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


def train(agent, num_envs: int, env_steps: int, lam: float = 0.0, g_fn=None, seed: int = 1, on_step=None,
          updates: list | None = None):
    """The training loop of gspd.py in miniature; g_fn(obs) gives the window product (0 by default).
    The stats of each update are appended to `updates` if given."""
    env = PointMass(num_envs, seed)
    obs = env.reset()
    for step in range(env_steps):
        action = agent.act(obs)
        next_obs, reward, terminated, truncated = env.step(action)
        g = np.zeros(num_envs, np.float32) if g_fn is None else g_fn(next_obs)
        agent.store(obs, action, reward, g, terminated, truncated, next_obs)
        if agent.ready():
            stats = agent.update(lam)
            if updates is not None:
                updates.append(stats)
        obs = env.reset() if truncated[0] else next_obs  # obs = next_obs, except across a reset
        if on_step is not None:
            on_step(step, obs)
    return obs


def params(agent, nets=("actor", "critics")) -> list[torch.Tensor]:
    return [p.detach().clone() for net in nets for p in getattr(agent, net).parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b))


SMALL_PPO = PPOConfig(rollout_steps=40)
QUICK_PPO = PPOConfig(rollout_steps=40, update_epochs=2, num_minibatches=4)  # where the test is not about learning
SMALL_TD3 = TD3Config(hidden=64, batch_size=64, warmup_steps=400, buffer_size=10_000, updates_per_step=1.0)
QUICK_TD3 = replace(SMALL_TD3, updates_per_step=0.25)  # the default: a gradient step per 4 transitions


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
    (lambda: PPO(1, 1, 16, replace(SMALL_PPO, num_minibatches=4), seed=0), 16, 10 * 40),  # 10 updates, 400 gradient steps
    (lambda: TD3(1, 1, 8, SMALL_TD3, seed=0), 8, 150),        # 1 200 transitions, 800 gradient steps
], ids=["ppo", "td3"])
def test_agent_learns_point_mass(make, num_envs, env_steps):
    agent = make()
    train(agent, num_envs, env_steps)
    trained = average_return(lambda obs: agent.act(obs, deterministic=True))
    no_skill, best = baselines()  # about −10 (standing still beats uniform noise) and −0.6
    assert trained > no_skill + 0.6 * (best - no_skill), (trained, no_skill, best)


# ---- λ is applied at update time, in the policy's loss only -------------------------------------------------------------------

def g_near_origin(obs: np.ndarray) -> np.ndarray:
    return (np.abs(obs[:, 0]) < 0.3).astype(np.float32)


@pytest.mark.parametrize("make, env_steps", [
    (lambda: PPO(1, 1, 4, QUICK_PPO, seed=0), 40),
    (lambda: TD3(1, 1, 4, SMALL_TD3, seed=0), 110),
], ids=["ppo", "td3"])
def test_lam_passed_to_update_changes_the_policy(make, env_steps):
    runs = {}
    for lam in (0.0, 5.0):
        agent = make()
        train(agent, 4, env_steps, lam=lam, g_fn=g_near_origin)
        runs[lam] = params(agent, ["actor"])
    assert not same(runs[0.0], runs[5.0])


def by_hand_advantages(**cfg):
    """advantages() of one env's 3 steps, truncated at t = 2; γ = λ_GAE = 0.5; no reward scaling; each critic set to
    a constant: V_r ≡ 2 and V_h ≡ 0.25 (V_h values the windows lost, in h̃ = (1 − γ)·(1 − g) units)."""
    agent = PPO(1, 1, 1, PPOConfig(rollout_steps=3, gamma=0.5, gae_lambda=0.5, scale_reward=False, hidden=4, **cfg), seed=0)
    with torch.no_grad():
        agent.critics.weights[-1].zero_()
        agent.critics.biases[-1].copy_(torch.tensor([2.0, 0.25]).view(2, 1, 1))
    buf = agent.buffer
    buf.rewards[:, 0], buf.g[:, 0], buf.truncated[2, 0], buf.t = [1, 0, 3], [1, 1, 0], True, 3
    return agent.advantages()


def test_ppo_advantages_of_both_critics_by_hand():
    advantages, returns, values = by_hand_advantages()
    # r: δ = r + .5·2 − 2 = [0, −1, 2] (the truncation bootstraps), Â = [0 + .25·(−1 + .25·2), −1 + .25·2, 2]
    assert torch.allclose(advantages[0, :, 0], torch.tensor([-0.125, -0.5, 2.0]))
    # h̃ = .5·(1 − g) = [0, 0, .5]: δ = h̃ + .5·.25 − .25 = [−.125, −.125, .375], Â = [−.125 + .25·Â_1, −.125 + .25·.375, .375]
    assert torch.allclose(advantages[1, :, 0], torch.tensor([-0.1328125, -0.03125, 0.375]))
    assert torch.allclose(returns, advantages + values) and torch.allclose(values[:, :, 0], torch.tensor([[2.0] * 3, [0.25] * 3]))


def test_the_time_limit_ends_the_bootstrap_as_cleanrl_does_only_when_asked():
    # The by-hand rollout above, with bootstrap_time_limit=0: the truncation at t = 2 drops V_r(s'_2) = 2 from δ_2.
    advantages, _, _ = by_hand_advantages(bootstrap_time_limit=False)
    assert torch.allclose(advantages[0, :, 0], torch.tensor([-0.125 - 0.25 * 0.25, -0.5 - 0.25, 1.0]))


def test_value_loss_by_hand_unclipped_and_clipped_as_cleanrl():
    new, old, returns = torch.tensor([[3.0, 0.0]]), torch.tensor([[1.0, 0.5]]), torch.tensor([[4.0, 1.0]])
    assert torch.allclose(value_loss(new, old, returns, None), torch.tensor([0.5 * (1 + 1) / 2]))
    # clipped to old ± .5 = [1.5, 0.0]: losses (4 − 1.5)² = 6.25 against 1, and (1 − 0)² = 1 against 1
    assert torch.allclose(value_loss(new, old, returns, 0.5), torch.tensor([0.5 * (6.25 + 1) / 2]))


def test_combine_weighs_literally_then_standardises():
    adv_r, adv_g = torch.tensor([1.0, 2.0, 3.0]), torch.tensor([0.0, 0.0, 3.0])
    z = lambda x: (x - x.mean()) / x.std()
    assert torch.allclose(combine(adv_r, adv_g, 0.0), torch.tensor([-1.0, 0.0, 1.0]))   # λ = 0: the reward alone
    assert torch.allclose(combine(adv_r, adv_g, 3.0), z(torch.tensor([1.0, 2.0, 12.0])))  # the advantage of r + 3g
    assert torch.allclose(combine(10 * adv_r, 10 * adv_g, 3.0), combine(adv_r, adv_g, 3.0))  # a common scale cancels
    assert torch.allclose(combine(adv_r, adv_g, 1e6), z(adv_g), atol=1e-5)              # λ → ∞: the constraint alone


def filled_ppo(seed: int = 0, cfg: PPOConfig = SMALL_PPO) -> PPO:
    """A PPO agent with one full rollout of the point mass (g near the origin), ready to update."""
    agent = PPO(1, 1, 4, cfg, seed=seed)
    train(agent, 4, cfg.rollout_steps - 1, g_fn=g_near_origin)  # stops one step short of the update
    env = PointMass(4, 9)
    obs = env.reset()
    action = agent.act(obs)
    next_obs, reward, terminated, truncated = env.step(action)
    agent.store(obs, action, reward, g_near_origin(next_obs), terminated, truncated, next_obs)
    assert agent.ready()
    return agent


def test_ppo_lam_enters_only_the_policy_loss():
    # advantages() takes no λ, so both critics' targets cannot depend on it; neither can their update,
    # since the actor's gradient is clipped apart from theirs.
    runs = {}
    for lam in (0.0, 5.0):
        agent = filled_ppo()
        agent.update(lam)
        runs[lam] = agent
    assert same(params(runs[0.0], ["critics"]), params(runs[5.0], ["critics"]))     # both critics: bit-identical
    assert not same(params(runs[0.0], ["actor"]), params(runs[5.0], ["actor"]))      # the policy: not


def filled_td3(cfg: TD3Config) -> TD3:
    agent, rng = TD3(3, 2, 4, cfg, seed=0), np.random.default_rng(0)
    for t in range(8):  # 32 transitions: the warm-up, then learning is due; episodes of 3 steps
        obs = rng.normal(size=(4, 3)).astype(np.float32)
        agent.store(obs, agent.act(obs), rng.normal(size=4), (rng.random(4) < 0.5).astype(np.float32),
                    np.zeros(4, bool), np.full(4, t % 3 == 2), obs + 0.1)
    agent.credit = 2.0  # exactly one delayed cycle: two critic steps, then one actor step
    return agent


def test_td3_critics_ignore_lam_and_only_the_actor_step_differs():
    agent = TD3(3, 2, 1, TD3Config(hidden=16, policy_noise=0.0), seed=0)
    rewards, g = torch.tensor([1.0, 2.0, 3.0]), torch.tensor([1.0, 0.0, 1.0])
    terminated, next_obs = torch.tensor([0.0, 0.0, 1.0]), torch.randn(3, 3)
    y = agent.td_targets(rewards, g, terminated, next_obs)
    q_next = agent.critics_target(next_obs, agent.target_actions(next_obs)).min(dim=1).values
    assert torch.allclose(y, torch.stack([rewards, g]) + 0.99 * (1 - terminated) * q_next)
    assert torch.equal(y[:, 2], torch.tensor([3.0, 1.0]))  # a termination drops the bootstrap

    runs = {}
    for lam in (0.0, 5.0):
        agent = filled_td3(TD3Config(hidden=16, batch_size=8, warmup_steps=32, policy_delay=2))
        agent.update(lam)
        runs[lam] = agent
    assert same(params(runs[0.0], ["critics", "critics_target"]), params(runs[5.0], ["critics", "critics_target"]))
    assert not same(params(runs[0.0], ["actor"]), params(runs[5.0], ["actor"]))


@pytest.mark.parametrize("make, scale", [
    (lambda units: filled_ppo(cfg=replace(SMALL_PPO, lam_in_reward_units=units)), lambda agent: agent.reward_scale()),
    (lambda units: filled_td3(TD3Config(hidden=16, batch_size=8, warmup_steps=32, lam_in_reward_units=units)),
     lambda agent: agent.ret_rms.std()),
], ids=["ppo", "td3"])
def test_lam_in_reward_units_is_lam_times_the_reward_scale(make, scale):
    # λ given in reward units acts as the raw λ·(1 − γ)·σ_G, σ_G the spread of the discounted returns
    in_units = make(True)
    in_units.update(5.0)
    raw_equivalent, raw_5 = make(False), make(False)
    raw_equivalent.update(5.0 * (1 - 0.99) * scale(in_units))
    raw_5.update(5.0)
    assert same(params(in_units, ["actor"]), params(raw_equivalent, ["actor"]))
    assert not same(params(in_units, ["actor"]), params(raw_5, ["actor"]))


def test_td3_reward_scale_is_the_spread_of_discounted_returns_from_each_episode_start():
    agent = filled_td3(TD3Config(hidden=16, batch_size=8, warmup_steps=32))
    rewards = np.stack([agent.buffer.rewards[4 * t: 4 * t + 4] for t in range(8)])          # (T, envs)
    done = np.stack([np.full(4, t % 3 == 2) for t in range(8)])
    expected = RunningMeanStd()
    expected.update(discounted_returns(rewards.astype(np.float64), done, 0.99).reshape(-1))
    assert agent.ret_rms.std() == pytest.approx(expected.std(), rel=1e-6)


# ---- the spread of the ∇V_g estimate (PPO's measure_g_grad) ------------------------------------------

G_GRAD_KEYS = ("g_grad_var", "g_grad_rel_var", "g_grad_norm")


def test_measure_g_grad_changes_nothing_else():
    runs = []
    for measure in (False, True):  # 2 updates of 4 envs x 40 steps: 2 episodes per column
        cfg = PPOConfig(rollout_steps=40, update_epochs=2, num_minibatches=4, measure_g_grad=measure)
        agent, updates = PPO(1, 1, 4, cfg, seed=0), []
        train(agent, 4, 80, lam=1.0, g_fn=g_near_origin, updates=updates)
        runs.append((params(agent), updates, agent.gen.get_state()))
    (params_off, updates_off, gen_off), (params_on, updates_on, gen_on) = runs
    assert same(params_off, params_on) and torch.equal(gen_off, gen_on)
    for off, on in zip(updates_off, updates_on):
        assert off == {k: v for k, v in on.items() if k not in G_GRAD_KEYS}
        assert all(np.isfinite(on[k]) and on[k] > 0 for k in G_GRAD_KEYS), on


def test_g_grad_is_zero_without_g_and_nan_without_two_episodes():
    agent, updates = PPO(1, 1, 4, PPOConfig(rollout_steps=40, measure_g_grad=True), seed=0), []
    train(agent, 4, 40, updates=updates)  # g ≡ 0
    assert updates[0]["g_grad_var"] == 0 and updates[0]["g_grad_norm"] == 0
    assert np.isnan(updates[0]["g_grad_rel_var"])  # 0 / 0
    agent, updates = PPO(1, 1, 1, PPOConfig(rollout_steps=30, measure_g_grad=True), seed=0), []
    train(agent, 1, 30, g_fn=g_near_origin, updates=updates)  # one finished episode, one unfinished
    assert all(np.isnan(updates[0][k]) for k in G_GRAD_KEYS)


def test_g_grad_matches_per_step_autograd():
    # 2 envs x 5 steps. Env 0: terminated at t = 1, truncated at t = 4 -> episodes {0, 1}, {2, 3, 4};
    # env 1: truncated at t = 2 -> episode {0, 1, 2}, then {3, 4} unfinished (left out).
    agent = PPO(2, 1, 2, PPOConfig(rollout_steps=5, hidden=4, measure_g_grad=True), seed=0)
    buf, rng = agent.buffer, np.random.default_rng(0)
    buf.obs[:], buf.actions[:] = rng.normal(size=buf.obs.shape), rng.normal(size=buf.actions.shape)
    buf.g[:] = np.array([[1, 0], [1, 1], [0, 1], [1, 1], [1, 1]])
    buf.terminated[1, 0] = buf.truncated[4, 0] = buf.truncated[2, 1] = True
    buf.t = 5
    episodes = [  # (env, steps, reward-to-go G^g_t of g by hand)
        (0, [0, 1], [2, 1]), (0, [2, 3, 4], [2, 2, 1]), (1, [0, 1, 2], [2, 2, 1])]
    obs, actions, theta = agent._normalise(buf.obs), torch.as_tensor(buf.actions), list(agent.actor.parameters())
    per_episode = []
    for env, steps, to_go in episodes:
        total = torch.zeros(sum(p.numel() for p in theta))
        for t, G in zip(steps, to_go):
            logp = agent.actor.dist(obs[t, env]).log_prob(actions[t, env]).sum()
            total += G * torch.cat([d.flatten() for d in torch.autograd.grad(logp, theta)])
        per_episode.append(total)
    per_episode = torch.stack(per_episode)
    mean = per_episode.mean(0)
    var = ((per_episode - mean) ** 2).sum() / 2  # n − 1 = 2

    stats = agent.update(lam=1.0)  # measured before the epochs move the actor
    assert np.isclose(stats["g_grad_var"], var.item(), rtol=1e-5)
    assert np.isclose(stats["g_grad_norm"], mean.norm().item(), rtol=1e-5)
    assert np.isclose(stats["g_grad_rel_var"], (var / mean.pow(2).sum()).item(), rtol=1e-5)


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
    (lambda seed: PPO(1, 1, 4, QUICK_PPO, seed=seed), 100),   # checkpoint inside the third rollout
    (lambda seed: TD3(1, 1, 4, QUICK_TD3, seed=seed), 130),   # past warm-up, replay partly filled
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
    (lambda seed: PPO(1, 1, 4, QUICK_PPO, seed=seed), 80),
    (lambda seed: TD3(1, 1, 4, QUICK_TD3, seed=seed), 130),
], ids=["ppo", "td3"])
def test_same_seed_same_parameters(make, env_steps):
    runs = []
    for seed in (0, 0, 1):
        agent = make(seed)
        train(agent, 4, env_steps, lam=1.0, g_fn=g_near_origin)
        runs.append(params(agent))
    assert same(runs[0], runs[1]) and not same(runs[0], runs[2])


def test_ppo_lr_decays_to_zero_over_total_updates():
    agent, lrs = PPO(1, 1, 4, PPOConfig(rollout_steps=20, total_updates=4, lr=1e-3, update_epochs=1), seed=0), []
    train(agent, 4, 80, on_step=lambda step, obs: lrs.append(agent.optimizer.param_groups[0]["lr"]) if step % 20 == 19 else None)
    assert lrs == pytest.approx([1e-3, 0.75e-3, 0.5e-3, 0.25e-3])  # the lr of updates 0..3: the last one is still > 0


def test_ppo_reports_the_sigma_the_next_rollout_acts_with():
    agent = filled_ppo()
    stats = agent.update(1.0)
    assert stats["policy_std"] == agent.actor.log_std.exp().mean().item() and stats["policy_std"] != np.exp(SMALL_PPO.log_std_init)


def test_ppo_values_a_rollout_with_the_normaliser_it_acted_with():
    """docs/learner.md's item 13: the observation normaliser moves only at the end of update(), so the observations
    that advantages() values, batched after the rollout, are normalised exactly as the actor saw them, and the
    values are the critics' at the behaviour policy's time."""
    agent = PPO(1, 1, num_envs=4, cfg=PPOConfig(rollout_steps=20, num_minibatches=2, update_epochs=1), seed=0)
    train(agent, 4, 20)  # one update: the normaliser has moved once, away from its start
    assert agent.obs_rms.count > 1
    env, seen, values_then = PointMass(4, 5), [], []
    obs = env.reset()
    for _ in range(20):
        seen.append(agent._normalise(obs))
        with torch.no_grad():
            values_then.append(agent.critics(seen[-1]).squeeze(-1))
        action = agent.act(obs)
        next_obs, reward, terminated, truncated = env.step(action)
        agent.store(obs, action, reward, np.zeros(4, np.float32), terminated, truncated, next_obs)
        obs = next_obs
    assert agent.ready() and torch.equal(agent._normalise(agent.buffer.obs), torch.stack(seen))  # bit for bit
    _, _, values = agent.advantages()
    assert torch.allclose(values, torch.stack(values_then, dim=1), atol=1e-6)
