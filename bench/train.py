"""Throughput of the whole GSPD loop beside the raw env speed of the same tasks, sync and async side by side.

    python bench/train.py            (or: make bench-train)

Training steps/s include env stepping, batched inference, the window product, the agent's updates and
the CSV-free bookkeeping of gspd.train. The raw figures step the same batch of 8 envs with random
actions, episodes of 200 steps with their resets: in this process (sync), split in one block per core,
the first stepped here and the others by gspd's worker processes (async, `envs.Lockstep`), and in gymnasium's
AsyncVectorEnv, a process per env, with shared memory and autoreset off, as gspd would use it. The
"async/sync" column is the gain of --vector async over sync in training, measured back to back, so load from other
processes hits both alike. TD3 is timed in its learning phase only (after the random warm-up); "td3"
is TD3 as it trains by default, one gradient step per 4 env steps, "td3x1" with one per env step; "ppo1k" is PPO with a
rollout of 5 episodes per env (`--agent-opt rollout_steps=1000 --agent-opt num_minibatches=16`). The last column
is the share of the raw speed that sync training keeps: raw sync and sync training are measured in turn
`REPEATS` times, each raw figure just before its training, and the column gives the median of the ratios with their
range, so a burst of load from another process moves one pair, not the figure (the sync columns are medians too).
"""
import os
import sys
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import envs  # noqa: E402
import gspd  # noqa: E402

EPISODES, HORIZON = 6, 200  # per raw figure: 6 x 200 steps of 8 envs
REPEATS = 3                 # raw sync / sync training pairs per task


def raw_steps_per_s(vec, reset, num_envs: int) -> float:
    """Steps/s of `vec` (its step takes a batch of actions) under random actions, resets included."""
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for episode in range(EPISODES):
        reset(list(range(episode * num_envs, (episode + 1) * num_envs)))
        for _ in range(HORIZON):
            vec.step(rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32))
    rate = EPISODES * HORIZON * num_envs / (time.perf_counter() - start)
    vec.close()
    return rate


def raw_lockstep(cfg: gspd.Config) -> float:
    vec = gspd.make_envs(cfg, cfg.num_envs)
    return raw_steps_per_s(vec, vec.reset, cfg.num_envs)


def raw_gymnasium(cfg: gspd.Config) -> float:
    vec = gym.vector.AsyncVectorEnv([partial(envs.make, cfg.env, horizon=cfg.horizon)] * cfg.num_envs,
                                    shared_memory=True, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    return raw_steps_per_s(vec, lambda seeds: vec.reset(seed=seeds), cfg.num_envs)


def train_steps_per_s(cfg: gspd.Config, skip_steps: int = 0) -> float:
    rows = gspd.train(cfg)
    first = next(r for r in rows if r["steps"] > skip_steps)
    return (rows[-1]["steps"] - first["steps"]) / (rows[-1]["time"] - first["time"])


def main():
    warm = ("warmup_steps=1600",)
    rollout_1k = ("rollout_steps=1000", "num_minibatches=16")  # docs/learner.md: what the rollout's shape costs and buys
    cases = [
        ("ball-run", "ppo", gspd.Config(env="ball-run", episodes=80)),
        ("ball-circle", "ppo", gspd.Config(env="ball-circle", episodes=80)),
        ("ball-reach", "ppo", gspd.Config(env="ball-reach", algo="ppo", episodes=80)),
        ("car-run", "ppo", gspd.Config(env="car-run", episodes=40)),
        ("car-circle", "ppo", gspd.Config(env="car-circle", episodes=40)),
        ("car-reach", "td3x1", gspd.Config(env="car-reach", episodes=24,  # 1 gradient step per env step
                                            agent_opt=(*warm, "updates_per_step=1"))),
        ("car-reach", "td3", gspd.Config(env="car-reach", episodes=40, agent_opt=warm)),  # the default: 1 per 4
        ("ball-run", "td3", gspd.Config(env="ball-run", algo="td3", episodes=24, agent_opt=warm)),
        ("ball-run", "ppo1k", gspd.Config(env="ball-run", episodes=80, agent_opt=rollout_1k)),
        ("car-run", "ppo1k", gspd.Config(env="car-run", episodes=80, agent_opt=rollout_1k)),
    ]
    print(f"steps/s of 8 envs on {os.cpu_count()} cores")
    print(f"{'task':<12} {'algo':<6} {'raw sync':>9} {'raw gym async':>14} {'raw async':>10} "
          f"{'train sync':>11} {'train async':>12} {'async/sync':>11} {'train/raw sync (range)':>23}")
    for name, algo, cfg in cases:
        sync, asyn = replace(cfg, vector="sync"), replace(cfg, vector="async")
        skip = 1600 if cfg.algo == "td3" else 0
        pairs = np.array([(raw_lockstep(sync), train_steps_per_s(sync, skip)) for _ in range(REPEATS)])
        raw_sync, train_sync = np.median(pairs, axis=0)
        raw_gym, raw_async, train_async = raw_gymnasium(cfg), raw_lockstep(asyn), train_steps_per_s(asyn, skip)
        shares = pairs[:, 1] / pairs[:, 0]
        print(f"{name:<12} {algo:<6} {raw_sync:>9.0f} {raw_gym:>14.0f} {raw_async:>10.0f} {train_sync:>11.0f} "
              f"{train_async:>12.0f} {train_async / pairs[-1, 1]:>10.2f}x "
              f"{np.median(shares):>10.2f} ({shares.min():.2f}-{shares.max():.2f})", flush=True)


if __name__ == "__main__":
    main()
