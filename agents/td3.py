"""TD3: twin delayed deep deterministic policy gradient (Fujimoto et al., 2018), following the author's
algorithm step by step, with the reward and the constraint valued by critics of their own (the
TD3-Lagrangian layout). Actions live in [-1, 1], so every noise scale is in action units.

    four critics     Q_r1, Q_r2 for the reward r, Q_g1, Q_g2 for the window product g
    target action    ã = clip(μ'(s') + clip(ε, −c, c), −1, 1),  ε ~ N(0, σ̃²)    target policy smoothing
    critic targets   y_r = r + γ·(1 − term)·min(Q'_r1(s', ã), Q'_r2(s', ã))      clipped double Q, per signal
                     y_g = g + γ·(1 − term)·min(Q'_g1(s', ã), Q'_g2(s', ã))
                     (only a termination zeroes the bootstrap; a time-limit truncation does not)
    critic loss      Σ_i E[(Q_ri(s, a) − y_r)²] + Σ_i E[(Q_gi(s, a) − y_g)²]
    actor loss       −E[Q_r1(s, μ(s)) + λ_raw·Q_g1(s, μ(s))] / (1 + λ_raw), every `policy_delay` critic steps,
                     λ_raw = λ·(1 − γ)·σ_G (`lagrangian_weight`), λ the value passed to update() in units of
                     the reward's scale (σ_G: running std of the discounted returns G_t = γ·G_{t−1} + r_t, as
                     PPO's; λ_raw = λ with lam_in_reward_units=0), the only place λ enters; followed by
    target nets      θ' ← τ·θ + (1 − τ)·θ'
    behaviour        a = clip(μ(s) + N(0, σ²), −1, 1), uniform in [-1, 1] for the first warmup_steps

Since Q_r + λ_raw·Q_g is the value of r + λ_raw·g, the actor still maximises Algorithm 1's reward, and a stored
transition never has to be re-scored when λ moves: the critics learn r and g, which λ does not change.
No observation normaliser, as in the author's code: with a replay buffer, a moving normaliser would
silently change the meaning of every stored transition.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .lagrangian import lagrangian_weight
from .ppo import RunningMeanStd
from .stacked import StackedMLP


@dataclass(frozen=True)
class TD3Config:
    hidden: int = field(default=64, metadata={"help": "width of the two ReLU layers of actor and critics"})
    batch_size: int = field(default=128, metadata={"help": "transitions per gradient step"})
    lr: float = field(default=3e-4, metadata={"help": "Adam learning rate of actor and critics"})
    gamma: float = field(default=0.99, metadata={"help": "discount factor γ"})
    tau: float = field(default=0.005, metadata={"help": "target-network averaging rate τ"})
    policy_noise: float = field(default=0.2, metadata={"help": "std σ̃ of the target-smoothing noise"})
    noise_clip: float = field(default=0.5, metadata={"help": "target-smoothing noise clipped to ±noise_clip"})
    policy_delay: int = field(default=2, metadata={"help": "critic steps per actor and target step"})
    expl_noise: float = field(default=0.1, metadata={"help": "std σ of the Gaussian exploration noise"})
    warmup_steps: int = field(default=25_000, metadata={"help": "transitions of uniform random actions before learning (the author's 25 000)"})
    buffer_size: int = field(default=1_000_000, metadata={"help": "replay capacity; the oldest are overwritten"})
    updates_per_step: float = field(default=0.25, metadata={"help": "gradient steps per stored transition (one per 4: half the time of one per step, docs/learner.md)"})
    lam_in_reward_units: bool = field(default=True, metadata={"help": "λ weighs g in units of the reward's scale: the actor maximises r + λ·(1 − γ)·σ_G·g"})


# ---- networks -----------------------------------------------------------------------------------

def _mlp(n_in: int, hidden: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, n_out))


class Critics(nn.Module):
    """Q_r1, Q_r2, Q_g1, Q_g2 of (s, a): four independent networks as one stack; forward gives (2, 2, B),
    indexed [signal (r, g), twin, batch]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: int):
        super().__init__()
        self.nets = StackedMLP(4, [obs_dim + act_dim, hidden, hidden, 1], nn.ReLU)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.nets(torch.cat([obs, action], dim=-1)).view(2, 2, -1)


# ---- replay buffer ------------------------------------------------------------------------------

class ReplayBuffer:
    """Float32 ring buffer of transitions; r and g kept apart, one for each pair of critics."""

    FIELDS = ("obs", "actions", "rewards", "g", "terminated", "next_obs")

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        self.obs = np.zeros((capacity, obs_dim), np.float32)       # s
        self.actions = np.zeros((capacity, act_dim), np.float32)   # a, as sent to the env
        self.rewards = np.zeros(capacity, np.float32)              # task reward r
        self.g = np.zeros(capacity, np.float32)                    # window product g ∈ {0, 1}
        self.terminated = np.zeros(capacity, np.float32)           # 1 only at a termination, never a truncation
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)  # true s', before any reset
        self.capacity, self.ptr, self.size = capacity, 0, 0

    def add(self, *rows: np.ndarray) -> None:  # each row batched over envs
        idx = (self.ptr + np.arange(len(rows[0]))) % self.capacity
        for name, value in zip(self.FIELDS, rows):
            getattr(self, name)[idx] = value
        self.ptr = int(idx[-1] + 1) % self.capacity
        self.size = min(self.size + len(idx), self.capacity)

    def sample(self, idx: np.ndarray) -> list[torch.Tensor]:
        return [torch.as_tensor(getattr(self, name)[idx]) for name in self.FIELDS]

    def state_dict(self) -> dict:  # the filled part, as tensors: torch.load(weights_only=True) takes them
        return {"ptr": self.ptr, "size": self.size,
                **{name: torch.tensor(getattr(self, name)[: self.size]) for name in self.FIELDS}}

    def load_state_dict(self, d: dict) -> None:
        self.ptr, self.size = d["ptr"], d["size"]
        for name in self.FIELDS:
            getattr(self, name)[: self.size] = d[name].numpy()


# ---- agent --------------------------------------------------------------------------------------

class TD3:
    def __init__(self, obs_dim: int, act_dim: int, num_envs: int, cfg: TD3Config = TD3Config(), seed: int = 0):
        self.cfg, self.act_dim = cfg, act_dim
        with torch.random.fork_rng(devices=[]):  # seeded init without touching the global RNG
            torch.manual_seed(seed)
            self.actor = nn.Sequential(_mlp(obs_dim, cfg.hidden, act_dim), nn.Tanh())
            self.critics = Critics(obs_dim, act_dim, cfg.hidden)
        self.actor_target, self.critics_target = copy.deepcopy(self.actor), copy.deepcopy(self.critics)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.lr, fused=True)
        self.rng = np.random.default_rng(seed)          # warm-up actions, exploration noise, minibatches
        self.gen = torch.Generator().manual_seed(seed)  # target-smoothing noise
        self.buffer = ReplayBuffer(cfg.buffer_size, obs_dim, act_dim)
        self.stored = 0      # transitions stored so far (keeps counting past the capacity)
        self.credit = 0.0    # gradient steps owed: updates_per_step × transitions since the last update
        self.critic_steps = 0
        self.returns = np.zeros(num_envs)  # G_t = γ·G_{t−1} + r_t from each episode's start, per env
        self.ret_rms = RunningMeanStd()    # its spread σ_G: the reward's scale, the unit λ may be given in
        self.last_stats = dict.fromkeys(("critic_loss", "actor_loss", "q_r", "q_g"), float("nan"))

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        if not deterministic and self.stored < self.cfg.warmup_steps:
            return self.rng.uniform(-1.0, 1.0, (len(obs), self.act_dim)).astype(np.float32)
        with torch.inference_mode():
            action = self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()
        if deterministic:
            return action
        noise = self.rng.normal(0.0, self.cfg.expl_noise, action.shape).astype(np.float32)
        return np.clip(action + noise, -1.0, 1.0)

    def store(self, obs, action, reward, g, terminated, truncated, next_obs) -> None:
        # `truncated` is not stored: at a time limit the next state's value still counts.
        self.buffer.add(obs, action, reward, g, terminated, next_obs)
        self.returns = self.cfg.gamma * self.returns + reward
        self.ret_rms.update(self.returns)
        self.returns[terminated | truncated] = 0.0
        self.stored += len(obs)
        if self.ready():  # learning starts after the warm-up, updates_per_step gradient steps per transition from then on
            self.credit += self.cfg.updates_per_step * len(obs)

    def seed_noise(self, seed: int) -> None:
        """Re-seed the exploration noise (and the minibatches), e.g. for a reproducible stochastic evaluation."""
        self.rng = np.random.default_rng(seed)

    def ready(self) -> bool:
        return self.stored >= self.cfg.warmup_steps

    def target_actions(self, next_obs: torch.Tensor) -> torch.Tensor:
        noise = torch.randn(next_obs.shape[0], self.act_dim, generator=self.gen) * self.cfg.policy_noise
        noise = noise.clamp(-self.cfg.noise_clip, self.cfg.noise_clip)
        return (self.actor_target(next_obs) + noise).clamp(-1.0, 1.0)

    @torch.no_grad()
    def td_targets(self, rewards, g, terminated, next_obs) -> torch.Tensor:
        """(2, B): y_r and y_g, each bootstrapped from the smaller of its two target critics."""
        q_next = self.critics_target(next_obs, self.target_actions(next_obs)).min(dim=1).values
        return torch.stack([rewards, g]) + self.cfg.gamma * (1.0 - terminated) * q_next

    def update(self, lam: float) -> dict[str, float]:
        cfg = self.cfg
        steps = round(self.credit)
        self.credit -= steps
        lam = lagrangian_weight(lam, cfg.gamma, self.ret_rms.std(), cfg.lam_in_reward_units)  # raw units
        critic_losses, actor_losses, q_r, q_g = [], [], [], []
        for _ in range(steps):
            idx = self.rng.integers(0, self.buffer.size, cfg.batch_size)
            obs, actions, rewards, g, terminated, next_obs = self.buffer.sample(idx)
            y = self.td_targets(rewards, g, terminated, next_obs)
            q = self.critics(obs, actions)                                        # (2, 2, B)
            critic_loss = 4 * F.mse_loss(q, y[:, None].expand_as(q))              # the sum of four MSEs
            self.critic_opt.zero_grad()
            critic_loss.backward()
            self.critic_opt.step()
            self.critic_steps += 1
            critic_losses.append(critic_loss.item())
            q_r.append(q[0, 0].mean().item())
            q_g.append(q[1, 0].mean().item())

            # Delayed policy update: the actor follows critics that have had time to settle.
            if self.critic_steps % cfg.policy_delay == 0:
                q_pi = self.critics(obs, self.actor(obs))[:, 0]                    # Q_r1, Q_g1, as the paper's Q_1
                actor_loss = -(q_pi[0] + lam * q_pi[1]).mean() / (1.0 + lam)
                self.actor_opt.zero_grad()
                actor_loss.backward()
                self.actor_opt.step()
                actor_losses.append(actor_loss.item())
                with torch.no_grad():
                    for net, target in ((self.actor, self.actor_target), (self.critics, self.critics_target)):
                        for p, p_target in zip(net.parameters(), target.parameters()):
                            p_target.lerp_(p, cfg.tau)

        # A call without an actor step (possible with few envs) repeats the latest actor loss.
        for key, values in (("critic_loss", critic_losses), ("actor_loss", actor_losses), ("q_r", q_r), ("q_g", q_g)):
            if values:
                self.last_stats[key] = float(np.mean(values))
        return {**self.last_stats, "grad_steps": float(steps), "reward_scale": self.ret_rms.std()}

    def state_dict(self) -> dict:
        # Deep copies, so the checkpoint does not change as training goes on (the buffer copies itself).
        return {**copy.deepcopy({
            "actor": self.actor.state_dict(), "critics": self.critics.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critics_target": self.critics_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "rng": self.rng.bit_generator.state, "gen": self.gen.get_state(), "stored": self.stored,
            "credit": self.credit, "critic_steps": self.critic_steps, "last_stats": self.last_stats,
            "returns": torch.tensor(self.returns), "ret_rms": self.ret_rms.state_dict(),
        }), "buffer": self.buffer.state_dict()}

    def load_state_dict(self, d: dict) -> None:
        d = {**copy.deepcopy({k: v for k, v in d.items() if k != "buffer"}), "buffer": d["buffer"]}
        for name in ("actor", "critics", "actor_target", "critics_target", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(d[name])
        self.rng.bit_generator.state = d["rng"]
        self.gen.set_state(d["gen"])
        self.stored, self.credit, self.critic_steps = d["stored"], d["credit"], d["critic_steps"]
        self.last_stats = d["last_stats"]
        self.returns = d["returns"].numpy().copy()
        self.ret_rms.load_state_dict(d["ret_rms"])
        self.buffer.load_state_dict(d["buffer"])
