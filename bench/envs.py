"""Env steps/s of gspd's six tasks under random actions, beside PyPI `bullet-safety-gym`.

    make bench-envs        (or: python bench/envs.py [--ref-python PATH] [--seconds 1] [--repeats 3])

The reference is PyPI's bullet-safety-gym 1.4.0, a fork of the original benchmark with the same agents
and Python overhead but other time steps and another Reach task (docs/envs.md, section 6). It pins an
older gymnasium, so it lives in a venv of its own: `make bench-envs` builds .venv-ref/ from
requirements-ref.txt when missing. It runs in a worker subprocess of that interpreter (--ref-python or
$GSPD_REF_PYTHON; the current interpreter if it can import bullet_safety_gym). Both sides step uniform
random actions drawn up front, reset at the end of each episode (gspd: horizon 200; PyPI: its
TimeLimit, env checker off), and time for --seconds per measurement after a warm-up. Measurements
alternate gspd / PyPI task by task, and each figure is the best of --repeats, so load from other
processes on the 2-core machine hits both sides alike.
"""
import argparse
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

NAMES = ("ball-run", "ball-circle", "ball-reach", "car-run", "car-circle", "car-reach")
TARGETS = {"ball-run": 5.0, "ball-circle": 5.0, "ball-reach": 3.0,  # the project's goals: gspd / PyPI
           "car-run": 1.5, "car-circle": 1.5, "car-reach": 1.5}


def steps_per_s(env, seconds, warmup=200):
    """Random-action steps/s of a gymnasium-style env (5-tuple step), resets included."""
    actions = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    env.reset(seed=0)
    steps, start = -warmup, 0.0
    while steps < 0 or time.perf_counter() - start < seconds:
        for _ in range(100):
            _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
            steps += 1
            if terminated or truncated:
                env.reset()
        if steps == 0:
            start = time.perf_counter()
    return steps / (time.perf_counter() - start)


def ref_worker():
    """In the reference interpreter: read "name seconds" lines, answer steps/s of Safety*-v0."""
    import bullet_safety_gym  # noqa: F401  (registers the Safety*-v0 ids)
    import gymnasium

    built = {}
    for line in sys.stdin:
        name, seconds = line.split()
        if name not in built:
            agent, task = name.title().split("-")
            built[name] = gymnasium.make(f"Safety{agent}{task}-v0", disable_env_checker=True)
        print("steps/s", steps_per_s(built[name], float(seconds)), flush=True)


def find_ref_python(option):
    if option or os.environ.get("GSPD_REF_PYTHON"):
        return option or os.environ["GSPD_REF_PYTHON"]
    return sys.executable if importlib.util.find_spec("bullet_safety_gym") else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ref-python", help="interpreter with PyPI bullet-safety-gym installed")
    parser.add_argument("--seconds", type=float, default=1.0, help="timed seconds per figure")
    parser.add_argument("--repeats", type=int, default=3, help="figures per task; best is kept")
    parser.add_argument("--tasks", nargs="+", default=NAMES, choices=NAMES)
    parser.add_argument("--ref-worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.ref_worker:
        return ref_worker()

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import envs

    ref_python = find_ref_python(args.ref_python)
    ref = None
    if ref_python:
        check = subprocess.run([ref_python, "-c", "import bullet_safety_gym"], capture_output=True)
        if check.returncode:
            sys.exit(f"{ref_python} cannot import bullet_safety_gym")
        ref = subprocess.Popen([ref_python, __file__, "--ref-worker"], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    else:
        print("PyPI bullet-safety-gym not found: pass --ref-python or set GSPD_REF_PYTHON")

    print(f"{'task':12} {'gspd steps/s':>13} {'PyPI steps/s':>13} {'ratio':>6} {'target':>7}")
    for name in args.tasks:
        env = envs.make(name)
        ours, theirs = [], []
        for _ in range(args.repeats):
            ours.append(steps_per_s(env, args.seconds))
            if ref:
                ref.stdin.write(f"{name} {args.seconds}\n")
                ref.stdin.flush()
                line = "banner"
                while line and not line.startswith("steps/s"):  # skip pybullet's build banner
                    line = ref.stdout.readline()
                if not line:
                    sys.exit("the reference worker exited early")
                theirs.append(float(line.split()[1]))
        env.close()
        row = f"{name:12} {max(ours):13.0f}"
        if theirs:
            ratio = max(ours) / max(theirs)
            verdict = "ok" if ratio >= TARGETS[name] else "MISSED"
            row += f" {max(theirs):13.0f} {ratio:5.1f}x {TARGETS[name]:5.1f}x  {verdict}"
        print(row, flush=True)
    if ref:
        ref.stdin.close()
        ref.wait()


if __name__ == "__main__":
    main()
