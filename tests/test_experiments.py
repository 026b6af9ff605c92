"""The Table 1 grid on a tiny budget: local process pool, read-back on re-run, and Ray."""
import importlib.util
import json

import pytest
from click.testing import CliRunner

import experiments
import gspd

BASE = dict(episodes=4, horizon=20, num_envs=2, window=2, live=False)


def grid(tmp_path, **kw):
    return experiments.table(["ball-run"], [0], 3, {**BASE, "out": str(tmp_path / "runs")}, results=tmp_path / "results", **kw)


@pytest.fixture(scope="module")
def grid_dir(tmp_path_factory):
    """One tiny grid (4 runs), shared by the tests that read it."""
    path = tmp_path_factory.mktemp("grid")
    return path, grid(path, workers=2, ray_address=None)


def test_table_runs_the_four_settings_writes_table_and_curves_and_reads_back(grid_dir):
    tmp_path, text = grid_dir
    rows = [line for line in text.splitlines() if line.startswith("| ball-run")]
    assert [row.split("|")[2].strip() for row in rows] == ["Unconstrained", "CSRL", "PSRL", "GSRL-3"]
    assert (tmp_path / "results" / "table1.md").read_text() == text
    assert (tmp_path / "results" / "ball-run.png").stat().st_size > 0
    names = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert names == ["ball-run-N0-ppo-s0", "ball-run-N19-ppo-s0", "ball-run-N3-ppo-s0", "ball-run-unconstrained-ppo-s0"]
    # --vector auto: in a grid, where every core has a run, a run steps its envs in its own process
    assert {json.loads((tmp_path / "runs" / n / "config.json").read_text())["vector"] for n in names} == {"sync"}
    stamps = {n: (tmp_path / "runs" / n / "progress.csv").stat().st_mtime_ns for n in names}
    assert grid(tmp_path, workers=1, ray_address=None) == text  # finished runs are read back, not re-run
    assert stamps == {n: (tmp_path / "runs" / n / "progress.csv").stat().st_mtime_ns for n in names}


def test_table_command_rejects_an_unknown_env(tmp_path):
    res = CliRunner().invoke(gspd.cli, ["table", "--envs", "ball-run,ball-fly", "--results", str(tmp_path / "r")])
    assert res.exit_code == 2 and "ball-fly" in res.output and "car-reach" in res.output
    assert not (tmp_path / "r").exists()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is not installed (pip install -r requirements-ray.txt)")
def test_table_through_a_local_ray_instance(tmp_path):
    import ray
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        text = grid(tmp_path, workers=1, ray_address="auto")
    finally:
        ray.shutdown()
    assert text.count("| ball-run |") == 4
    assert len(list((tmp_path / "runs").iterdir())) == 4


def test_sweep_writes_the_table_and_plot_with_gradient_variance(grid_dir):
    tmp_path, _ = grid_dir  # N = 0 and N = T are the grid's CSRL and PSRL runs, read back
    base = {**BASE, "env": "ball-run", "out": str(tmp_path / "runs")}
    text = experiments.sweep([0, 19], [0], base, workers=2, ray_address=None, results=tmp_path / "results")
    rows = [line.split("|") for line in text.splitlines() if line.startswith("| ") and line[2] in "0123456789T"]
    assert [r[1].strip() for r in rows] == ["0", "T"]
    assert all("nan" not in r[4] for r in rows)  # PPO measured the variance from its batches
    assert (tmp_path / "results" / "nsweep.png").stat().st_size > 0
