"""Goals reached on the Reach tasks by saved policies: the evaluation episodes of `gspd.py eval`, counted.

    python bench/goals.py runs/ball-reach-N5-ppo-s0 [more run folders]

A Reach goal pays +5 in the step it is reached, and nothing else pays more than a fraction of that, so a step
whose reward exceeds 2.5 is a goal. The policy acts deterministically on the same 200 start states as
`gspd.py eval --episodes 200` (it is that evaluation). Prints goals per episode and the share of episodes with one.
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gspd  # noqa: E402

EPISODES, GOAL = 200, 2.5

for run_dir in map(Path, sys.argv[1:]):
    goals = np.zeros(EPISODES)  # per evaluation episode

    def tally(first, t, r, c):
        goals[first: first + len(r)] += np.asarray(r) > GOAL

    gspd.evaluate(gspd.load_config(run_dir), run_dir, EPISODES, on_step=tally)
    print(f"{run_dir}: {goals.mean():.2f} goals per episode, {np.mean(goals > 0):.2f} of episodes with one")
