"""Hand-written RL agents for gspd; both value r and g with critics of their own and weigh them with the λ passed to
update(): each maximises r + w·g, w = lagrangian_weight(λ, γ, σ_G, lam_in_reward_units) (agents/lagrangian.py)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .lagrangian import lagrangian_weight
from .ppo import PPO, PPOConfig
from .td3 import TD3, TD3Config


class Agent(Protocol):
    """What gspd.py calls; every array is batched over num_envs (type hints only, no base class)."""

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray: ...
    def store(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, g: np.ndarray,
              terminated: np.ndarray, truncated: np.ndarray, next_obs: np.ndarray) -> None: ...
    def ready(self) -> bool: ...
    def update(self, lam: float) -> dict[str, float]: ...
    def state_dict(self) -> dict: ...
    def load_state_dict(self, d: dict) -> None: ...


__all__ = ["Agent", "PPO", "PPOConfig", "TD3", "TD3Config", "lagrangian_weight"]
