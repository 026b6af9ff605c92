"""Do pinned kernels make a seed's rows the same on two kinds of CPU, and what do they cost?

    python bench/kernels.py            (or: make bench-kernels)
    python bench/kernels.py --write    (store this machine's rows as the reference in tests/data/kernels.json)

torch and MKL pick their kernels for the CPU they run on, and kernels round differently, so the same seed can give
other rows on another kind of CPU. Two switches force one choice: ATEN_CPU_CAPABILITY (torch's own kernels) and
MKL_CBWR (MKL's "conditional bitwise reproducibility" branch). This script trains one short run (ball-run,
GSRL-5, seed 0, 60 episodes) in a fresh process per setting, alternating the settings REPEATS times, and prints
for each setting whether its rows equal those stored in tests/data/kernels.json by the machine named there, and
its median training time as × the unpinned run's in the same command. The rows of one machine under one setting are
checked to be the same on every repeat.
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import runfolder  # noqa: E402

REFERENCE = ROOT / "tests" / "data" / "kernels.json"
REPEATS = 3
SETTINGS = {"unpinned": {},
            "pinned avx2": {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"},
            "pinned compatible": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"}}
# The reference rows are the default learner's; they were written again for the paper's dual step (the bounded dual
# they were first written with has left the code), so a reference compares machines at one commit.
RUN = ["--env", "ball-run", "--N", "5", "--episodes", "60", "--seed", "0", "--no-live", "--vector", "sync"]


def rows(setting: dict) -> tuple[list[str], float]:
    """The run's progress.csv rows without their clock column, and the run's training time in seconds (that
    column's last value: the process's start-up is not in it)."""
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([sys.executable, str(ROOT / "gspd.py"), *RUN, "--out", out], check=True, capture_output=True,
                       env={**os.environ, **setting})
        (run_dir,) = Path(out).iterdir()
        lines = (run_dir / "progress.csv").read_text().splitlines()
    assert lines[0].endswith(",time")
    return [line.rsplit(",", 1)[0] for line in lines], float(lines[-1].rsplit(",", 1)[1])


def main() -> None:
    made = {name: [] for name in SETTINGS}
    times = {name: [] for name in SETTINGS}
    for _ in range(REPEATS):
        for name, setting in SETTINGS.items():
            r, seconds = rows(setting)
            made[name].append(r)
            times[name].append(seconds)
    for name, runs in made.items():
        assert all(r == runs[0] for r in runs), f"{name}: two runs on this machine gave different rows"
    here = runfolder.machine()
    if "--write" in sys.argv:
        REFERENCE.write_text(json.dumps({"machine": here, "rows": {n: r[0] for n, r in made.items()}}, indent=1) + "\n")
        print(f"wrote {REFERENCE.relative_to(ROOT)}: the rows of {here['cpu']} ({here['torch_cpu_capability']})")
    ref = json.loads(REFERENCE.read_text())
    there = f"{ref['machine']['cpu']} ({ref['machine']['torch_cpu_capability']})"
    print(f"this machine: {here['cpu']} ({here['torch_cpu_capability']}); reference rows from: {there}")
    print(f"{'setting':20} {'rows as the reference':>22} {'rows as unpinned here':>22} {'time x unpinned':>16}")
    base = statistics.median(times["unpinned"])
    for name, runs in made.items():
        print(f"{name:20} {str(runs[0] == ref['rows'][name]):>22} {str(runs[0] == made['unpinned'][0]):>22} "
              f"{statistics.median(times[name]) / base:>15.2f}x")


if __name__ == "__main__":
    main()
