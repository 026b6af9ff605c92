"""Training speed of this checkout against another one (e.g. an older commit), as ratios, runs taken in turn.

    git worktree add ../gspd-9ebb678 9ebb678
    .venv/bin/python bench/versus.py ../gspd-9ebb678

For ball-run (80 episodes) and car-run (40 episodes), each checkout trains in a fresh process of its own, in this
process's Python, with the envs in that process (sync) and one torch thread; the steps/s skip the first batch of
8 episodes (imports, warm-up). The two checkouts alternate `PAIRS` times, starting with the other one every second
pair, so a burst of load from another process moves one pair, not the figure: the ratio this/other is printed for
every pair, then their median and range.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

PAIRS = 5
CASES = (("ball-run", 80), ("car-run", 40))
ONE_RUN = """
import json, sys, torch
sys.path.insert(0, {code!r})
import gspd
torch.set_num_threads(1)
options = dict(env={env!r}, episodes={episodes}, live=False)
if "vector" in gspd.Config.__dataclass_fields__:  # older checkouts step in this process anyway
    options["vector"] = "sync"
rows = gspd.train(gspd.Config(**options))
first = rows[7]
print(json.dumps((rows[-1]["steps"] - first["steps"]) / (rows[-1]["time"] - first["time"])))
"""


def steps_per_s(code: Path, env: str, episodes: int) -> float:
    out = subprocess.run([sys.executable, "-c", ONE_RUN.format(code=str(code), env=env, episodes=episodes)],
                         cwd=code, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    this, other = Path(__file__).resolve().parents[1], Path(sys.argv[1]).resolve()
    print(f"training steps/s, this checkout ({this}) / the other ({other})")
    for env, episodes in CASES:
        ratios = []
        for i in range(PAIRS):
            order = (this, other) if i % 2 else (other, this)
            rate = {code: steps_per_s(code, env, episodes) for code in order}
            ratios.append(rate[this] / rate[other])
            print(f"{env:<9} pair {i}: this {rate[this]:6.0f}, other {rate[other]:6.0f}, ratio {ratios[-1]:.2f}", flush=True)
        print(f"{env:<9} ratio: median {np.median(ratios):.2f} (range {min(ratios):.2f}-{max(ratios):.2f})", flush=True)


if __name__ == "__main__":
    main()
