"""The learner study on the tuning seeds 10-12 (docs/learner.md, "The protocol"): every run it makes, in the order
it makes them, each recorded in results/tuning/<candidate>/<run>.json by experiments.run_one (train or resume,
evaluate both ways, record). A run with a record is not made again, so the study continues where it stopped, on any
machine:

    .venv/bin/python results/tuning/study.py                # all of it, two runs at a time
    .venv/bin/python results/tuning/study.py --list         # what is done and what is left
"""
from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
import envs  # noqa: E402
import experiments  # noqa: E402
from config import Config  # noqa: E402

SEEDS = (10, 11, 12)
GSRL, CSRL, CMDP = {"N": 5}, {"N": 0}, {"N": 0, "dual_on": "count"}

# (candidate, task, setting): a candidate is a folder of records; its Config overrides are CANDIDATES[candidate]
CANDIDATES = {
    "sgd-eta0.2": {"lam_lr": 0.2},   # the paper's step on S at two step sizes, 5x apart
    "sgd-eta1": {"lam_lr": 1.0},
    "cmdp-eta0.001": {"lam_lr": 0.001},  # PPO-Lagrangian's step on the episode's cost, over two orders of magnitude
    "cmdp-eta0.01": {"lam_lr": 0.01},
    "cmdp-eta0.1": {"lam_lr": 0.1},
    "pid-kp50-kd100": {"dual": "pid", "lam_lr": 1.0},  # Stooke et al.'s PID at its sized gains, eta as step 1 chose
    # step 6: a departure without a measurement against the standard an agent option switches to
    "std-clip-vloss": {"lam_lr": 1.0, "agent_opt": (*experiments.AGENT_OPT["ppo"], "clip_vloss=true")},
    "std-time-limit": {"lam_lr": 1.0, "agent_opt": (*experiments.AGENT_OPT["ppo"], "bootstrap_time_limit=false")},
    "std-td3-updates": {"lam_lr": 1.0, "agent_opt": (*experiments.AGENT_OPT["td3"], "updates_per_step=1")},
    "std-td3-warmup": {"lam_lr": 1.0, "agent_opt": (*experiments.AGENT_OPT["td3"], "warmup_steps=25000")},
    "warmup-600": {"lam_lr": 1.0, "lam_warmup": 600},  # step 5: OmniSafe's warm-up of the multiplier, a fifth of the run
    # step 7: the learner steps 1-6 chose, as a whole (both of CleanRL's standards that step 6 took)
    "std-cleanrl": {"lam_lr": 1.0, "agent_opt": (*experiments.AGENT_OPT["ppo"], "clip_vloss=true", "bootstrap_time_limit=false")},
}
ORDER = [  # steps 1 and 2 of the protocol, the most decisive cells first
    *[("sgd-eta0.2", "ball-run", GSRL), ("sgd-eta1", "ball-run", GSRL)],
    *[(c, "ball-run", CMDP) for c in ("cmdp-eta0.01", "cmdp-eta0.001", "cmdp-eta0.1")],
    *[(c, "ball-circle", GSRL) for c in ("sgd-eta0.2", "sgd-eta1")],
    *[(c, "car-run", GSRL) for c in ("sgd-eta0.2", "sgd-eta1")],
    *[(c, "car-circle", GSRL) for c in ("sgd-eta0.2", "sgd-eta1")],
    # then, at step 1's choice (eta_lam = 1), the cells the acceptance reads first: the PID on ball-run, GSRL-5 at
    # delta 0.1 on car-reach, and there at step 1's other step, TD3's own candidate (step 4)
    ("pid-kp50-kd100", "ball-run", GSRL),
    ("sgd-eta1", "car-reach", {"N": 5, "delta": 0.1}),
    ("sgd-eta0.2", "car-reach", {"N": 5, "delta": 0.1}),
    # step 2 on its second task, then step 3 and step 4's checks on the other tasks
    *[(c, "car-run", CMDP) for c in ("cmdp-eta0.01", "cmdp-eta0.001", "cmdp-eta0.1")],
    *[("pid-kp50-kd100", task, GSRL) for task in ("car-run", "ball-circle", "car-circle")],
    *[("sgd-eta1", task, CSRL) for task in ("ball-run", "car-run", "ball-circle", "car-circle")],
    *[("cmdp-eta0.001", task, CMDP) for task in ("ball-circle", "car-circle")],  # at step 2's choice
    # step 6, against sgd-eta1's GSRL-5 rows of step 1; TD3's at its step (step 4 kept 1.0 for it) against
    # sgd-eta1's car-reach rows, with the PID's terms at the end of a TD3 run
    *[(c, task, GSRL) for c in ("std-clip-vloss", "std-time-limit") for task in ("ball-run", "car-run")],
    # step 5 on the PPO tasks, against sgd-eta1's GSRL-5 rows of step 1 (before the TD3 runs, which take longest);
    # its ball-run seeds 10 and 11 missed a target that sgd-eta1 meets, which decides PPO's part, so its other PPO
    # cells were dropped from the queue (ball-circle's seed 10 had run by then, and its record stays)
    ("warmup-600", "ball-run", GSRL),
    # step 7: the chosen PPO learner as a whole, on the four PPO tasks; its ball-circle seed 10 collapsed, a target
    # that sgd-eta1 meets, so by step 7's rule its car cells left the queue and the learner with the time limit
    # alone (std-time-limit) runs on the circles instead
    *[("std-cleanrl", task, GSRL) for task in ("ball-run", "ball-circle")],
    *[("std-time-limit", task, GSRL) for task in ("ball-circle", "car-circle")],
    # TD3's cells of steps 6, 5 and 3, against sgd-eta1's car-reach rows of step 4. std-td3-warmup's seeds 10 and 11
    # made the author's 25 000 random transitions TD3's default (step 6), so the cells after it run on 25 000. Seed by
    # seed, the most decisive first: the author's update rate takes about 30 min a run beside another, so its seed 10
    # runs beside the others' cells; a candidate whose seed misses the car-reach target cannot be taken (the target is
    # every seed's), and its later seeds then leave the queue: the warm-up's seed 11 missed it, so its seed 12 left,
    # and the author's update rate's seed 10 missed it, so its seeds 11 and 12 left
    ("std-td3-warmup", "car-reach", {"N": 5, "delta": 0.1}),
    *[(c, "car-reach", {"N": 5, "delta": 0.1}, (seed,)) for c, seed in (
        ("warmup-600", 10), ("std-td3-updates", 10), ("pid-kp50-kd100", 10), ("warmup-600", 11),
        ("pid-kp50-kd100", 11), ("pid-kp50-kd100", 12))],
]


def jobs() -> list[tuple[dict, str]]:
    """(Config fields, records folder) of every run, in ORDER and seed order (an entry's fourth item: its seeds)."""
    out = []
    for candidate, task, setting, *seeds in ORDER:
        for seed in (seeds[0] if seeds else SEEDS):
            base = {"out": str(ROOT / "runs-tuning" / candidate), "live": False}
            cfg = experiments.grid_config(base, task, seed, **setting, **CANDIDATES[candidate])
            out.append((asdict(cfg), str(ROOT / "results" / "tuning" / candidate)))
    return out


def main() -> None:
    todo = [(cfg, rec) for cfg, rec in jobs() if not (Path(rec) / f"{Config(**cfg).name}.json").is_file()]
    if "--list" in sys.argv:
        print(f"{len(jobs()) - len(todo)} of {len(jobs())} runs recorded; left:")
        print("\n".join(f"  {Path(rec).name}/{Config(**cfg).name}" for cfg, rec in todo))
        return
    for rec in {rec for _, rec in todo}:
        Path(rec).mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(2, mp_context=envs.worker_context()) as pool:
        for run in pool.map(experiments.run_one, *zip(*todo)):
            print(run.cfg.name, "recorded", flush=True)


if __name__ == "__main__":
    main()
