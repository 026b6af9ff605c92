"""Goals reached on the Reach tasks by saved policies: the evaluation episodes of `gspd.py eval`, counted.

    python bench/goals.py runs/ball-reach-N5-ppo-s0 [more run folders]

A Reach goal pays +5 in the step it is reached, and nothing else pays more than a fraction of that, so a step
whose reward exceeds 2.5 is a goal. The policy acts deterministically on the same 200 start states as
`gspd.py eval --episodes 200`. Prints goals per episode and the share of episodes with at least one.
"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gspd  # noqa: E402

EPISODES, GOAL = 200, 2.5

for run_dir in map(Path, sys.argv[1:]):
    cfg, goals = gspd.load_config(run_dir), []
    torch.set_num_threads(1)
    with gspd.make_envs(cfg, cfg.num_envs) as vec:
        agent = gspd.make_agent(cfg, vec.observation_space.shape[0], vec.action_space.shape[0])
        gspd.load_checkpoint(run_dir, agent)
        for k in range(0, EPISODES, cfg.num_envs):
            count = np.zeros(cfg.num_envs)

            def tally(t, r, c):
                count[:] += np.asarray(r) > GOAL

            gspd.rollout(vec, agent, [gspd.episode_seed(cfg.seed, 1, k + i) for i in range(cfg.num_envs)], True, cfg.N,
                         on_step=tally)
            goals += list(count)
    print(f"{run_dir}: {np.mean(goals):.2f} goals per episode, {np.mean(np.array(goals) > 0):.2f} of episodes with one")
