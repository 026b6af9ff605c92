"""Throughput of the whole GSPD loop beside the raw env speed of the same tasks, in one process.

    python bench/train.py            (or: make bench-train)

Training steps/s include env stepping, batched inference, the window product, the agent's updates and
the CSV-free bookkeeping of gspd.train. The raw figure steps the same batch of envs with random actions,
so the ratio says how much of the loop's time the learning costs. TD3 is timed in its learning phase only
(after the random warm-up); "td3/4" is TD3 with one gradient step per 4 env steps, as the Table 1 grid
runs it on car-reach.
"""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import envs  # noqa: E402
import gspd  # noqa: E402


def raw_steps_per_s(name: str, num_envs: int, steps: int = 4000) -> float:
    vec = [envs.make(name) for _ in range(num_envs)]
    rng = np.random.default_rng(0)
    for i, env in enumerate(vec):
        env.reset(seed=i)
    start = time.perf_counter()
    for _ in range(steps // num_envs):
        for env in vec:
            _, _, _, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if truncated:
                env.reset()
    rate = steps / (time.perf_counter() - start)
    for env in vec:
        env.close()
    return rate


def train_steps_per_s(cfg: gspd.Config, skip_steps: int = 0) -> float:
    rows = gspd.train(cfg)
    first = next(r for r in rows if r["steps"] > skip_steps)
    return (rows[-1]["steps"] - first["steps"]) / (rows[-1]["time"] - first["time"])


def main():
    cases = [
        ("ball-run", "ppo", gspd.Config(env="ball-run", episodes=80)),
        ("car-run", "ppo", gspd.Config(env="car-run", episodes=40)),
        ("ball-run", "td3", gspd.Config(env="ball-run", algo="td3", episodes=24, agent_opt=("warmup_steps=1600",))),
        ("car-reach", "td3", gspd.Config(env="car-reach", episodes=24, agent_opt=("warmup_steps=1600",))),
        ("car-reach", "td3/4", gspd.Config(env="car-reach", episodes=40,  # the grid's 1 gradient step per 4 env steps
                                            agent_opt=("warmup_steps=1600", "updates_per_step=0.25"))),
    ]
    print(f"{'task':<10} {'algo':<6} {'raw env steps/s':>16} {'training steps/s':>17} {'ratio':>6}")
    for name, algo, cfg in cases:
        raw = raw_steps_per_s(name, cfg.num_envs)
        trained = train_steps_per_s(cfg, skip_steps=1600 if cfg.algo == "td3" else 0)
        print(f"{name:<10} {algo:<6} {raw:>16.0f} {trained:>17.0f} {trained / raw:>6.2f}", flush=True)


if __name__ == "__main__":
    main()
