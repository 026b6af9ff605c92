"""What the agents cost on this machine, with one torch thread as gspd.py runs them.

    python bench/agents.py            (or: make bench-agents)

Prints the per-step inference cost (act on 1 env and on a batch of 8), PPO's update cost per 2048
samples, and TD3's update cost per env step (updates_per_step = 1, so one gradient step per env step)
for several widths and batch sizes, with the agent-only ceiling on env steps/s that cost leaves the loop.
Observation sizes are ball-run's (7) and car-reach's (57); both have 2 actions. Random data: only time
is measured. Each figure is the median of a few repeats.
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from agents import PPO, TD3, PPOConfig, TD3Config  # noqa: E402

ACT_DIM = 2


def median_time(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def feed(agent, obs_dim: int, num_envs: int, steps: int, rng: np.random.Generator, update: bool = False) -> None:
    """act → store (→ update when ready) on random observations, as the training loop would."""
    for _ in range(steps):
        obs = rng.standard_normal((num_envs, obs_dim)).astype(np.float32)
        action = agent.act(obs)
        agent.store(obs, action, rng.standard_normal(num_envs).astype(np.float32),
                    (rng.random(num_envs) < 0.5).astype(np.float32), np.zeros(num_envs, bool),
                    np.zeros(num_envs, bool), obs)
        if update and agent.ready():
            agent.update(1.0)


def inference_ms(agent, obs_dim: int, num_envs: int, calls: int = 1000) -> float:
    obs = np.random.default_rng(0).standard_normal((num_envs, obs_dim)).astype(np.float32)
    return median_time(lambda: [agent.act(obs, deterministic=True) for _ in range(calls)], 3) / calls * 1e3


def ppo_update_us(obs_dim: int, threads: int = 1, rollout_steps: int = PPOConfig.rollout_steps,
                  num_minibatches: int = PPOConfig.num_minibatches) -> float:
    """PPO's update time per sample (µs) for a rollout of 8 envs x rollout_steps."""
    torch.set_num_threads(threads)
    cfg = PPOConfig(rollout_steps=rollout_steps, num_minibatches=num_minibatches)
    agent, rng = PPO(obs_dim, ACT_DIM, 8, cfg, seed=0), np.random.default_rng(0)

    def one_update():
        feed(agent, obs_dim, 8, rollout_steps, rng)  # refill the rollout (not timed below)
        start = time.perf_counter()
        agent.update(1.0)
        return time.perf_counter() - start

    cost = statistics.median(one_update() for _ in range(3)) / (8 * rollout_steps) * 1e6
    torch.set_num_threads(1)
    return cost


def td3_ms_per_env_step(obs_dim: int, hidden: int, batch_size: int, num_envs: int = 8, steps: int = 40) -> float:
    cfg = TD3Config(hidden=hidden, batch_size=batch_size, warmup_steps=2000, buffer_size=100_000, updates_per_step=1.0)
    agent, rng = TD3(obs_dim, ACT_DIM, num_envs, cfg, seed=0), np.random.default_rng(0)
    feed(agent, obs_dim, num_envs, cfg.warmup_steps // num_envs, rng)  # past the random warm-up
    return median_time(lambda: feed(agent, obs_dim, num_envs, steps, rng, update=True), 3) / (steps * num_envs) * 1e3


def main() -> None:
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread\n")

    print("inference, act(deterministic=True)     1 env: ms/call   8 envs: ms/call  (ms per env step)")
    for name, make in (("PPO 64-64", lambda d, n: PPO(d, ACT_DIM, n, seed=0)),
                       ("TD3 64-64", lambda d, n: TD3(d, ACT_DIM, n, TD3Config(hidden=64, buffer_size=1000), seed=0)),
                       ("TD3 256-256", lambda d, n: TD3(d, ACT_DIM, n, TD3Config(hidden=256, buffer_size=1000), seed=0))):
        for obs_dim in (7, 57):
            one, batch = inference_ms(make(obs_dim, 1), obs_dim, 1), inference_ms(make(obs_dim, 8), obs_dim, 8)
            print(f"  {name:<12} obs {obs_dim:>2}              {one:7.3f}          {batch:7.3f}  ({batch / 8:.3f})")

    cfg = PPOConfig()
    print(f"\nPPO update per sample, 8 envs, {cfg.update_epochs} epochs (x: against the default, in this run)")
    shapes = ((200, 4, ""), (1000, 16, ""), (1000, 32, ""), (256, 32, "CleanRL's 2048 x 32 minibatches of 64"))
    for obs_dim in (7, 57):
        base = ppo_update_us(obs_dim)
        print(f"  obs {obs_dim:>2}  (2 torch threads, default: {ppo_update_us(obs_dim, 2) / base:.2f}x)")
        rows = [(cfg.rollout_steps, cfg.num_minibatches, "default", base)]
        rows += [(steps, mb, note, ppo_update_us(obs_dim, rollout_steps=steps, num_minibatches=mb)) for steps, mb, note in shapes]
        for steps, minibatches, note, us in rows:
            print(f"    rollout {steps:>4} x {minibatches:>2} minibatches of {8 * steps // minibatches:>3}:"
                  f" {us:6.1f} us  {us / base:5.2f}x  {note}")

    print("\nTD3 learning phase, 8 envs, act + store + update per env step (1 gradient step each)")
    for obs_dim in (7, 57):
        for hidden, batch_size in ((256, 256), (128, 128), (64, 128), (64, 64)):
            ms = td3_ms_per_env_step(obs_dim, hidden, batch_size)
            mark = "  <- default" if (hidden, batch_size) == (TD3Config.hidden, TD3Config.batch_size) else ""
            print(f"  obs {obs_dim:>2}  {hidden:>3}-{hidden:<3} batch {batch_size:>3}: {ms:5.2f} ms"
                  f"  -> at most {1e3 / ms:4.0f} env steps/s before env cost{mark}")


if __name__ == "__main__":
    main()
