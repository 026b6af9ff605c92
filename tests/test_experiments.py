"""The grids on a tiny budget: records, training only what is missing, the table, the frontier, and the sweep.
workers=1 runs in this process, workers=2 a process pool (the frontier's test; tests/test_ray.py: on Ray)."""
import json
import shutil
import time
from dataclasses import asdict, replace
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

import envs
import experiments
import generated
import gspd
import records
import runfolder

pytestmark = pytest.mark.xdist_group("experiments")  # the tests share one grid: one worker runs them all

BASE = dict(episodes=4, horizon=20, num_envs=2, window=2, live=False, agent_opt=("update_epochs=1", "num_minibatches=2"))  # PPO: 2 steps


def grid(tmp_path, **kw):
    return experiments.table(["ball-run"], [0], 3, {**BASE, "out": str(tmp_path / "runs")}, results=tmp_path / "results",
                             **{"workers": 1, "ray_address": None, "eval_episodes": 4, **kw})


def stamps(path):
    return {p.name: p.stat().st_mtime_ns for p in sorted(path.iterdir())}


@pytest.fixture(scope="module")
def grid_dir(tmp_path_factory):
    """One tiny grid (5 runs), shared by the tests that read it."""
    path = tmp_path_factory.mktemp("grid")
    return path, grid(path)


NAMES = ["ball-run-N0-count-ppo-s0", "ball-run-N0-ppo-s0", "ball-run-N19-ppo-s0", "ball-run-N3-pid-ppo-s0",
         "ball-run-N3-ppo-s0", "ball-run-unconstrained-ppo-s0"]


def test_table_runs_the_six_settings_records_them_and_draws_from_the_records(grid_dir):
    tmp_path, text = grid_dir
    rows = [line for line in text.splitlines() if line.startswith("| ball-run")]
    assert [row.split("|")[2].strip() for row in rows] == ["Unconstrained", "CSRL (Alg. 1)", "CSRL (eq. 4)", "PSRL", "GSRL-3",
                                                           "GSRL-3 (PID)"]
    assert all(" / 4 = " in row for row in rows)  # each run evaluated (for 4 episodes here)
    claims = [line.split(" | ") for line in text.splitlines() if line.startswith("| GSRL-3 is") or line.startswith("| Unconstrained RL")]
    assert len(claims) == 6 and all(len(cells) == 4 and all(" of 1" in c for c in cells[1:]) for cells in claims)
    assert claims[2][0] == "| GSRL-3 is safer than the CMDP (CSRL, eq. 4)"
    assert (tmp_path / "results" / "table1.md").read_text() == text
    assert (tmp_path / "results" / "ball-run.png").stat().st_size > 0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == NAMES
    folder = tmp_path / "results" / "records"
    assert sorted(p.name for p in folder.iterdir()) == [f"{n}.json" for n in NAMES]
    rec = json.loads((folder / "ball-run-N0-count-ppo-s0.json").read_text())
    assert rec["config"]["dual_on"] == "count" and rec["config"]["budget"] == 0.05  # Theorem 2's threshold, d = delta
    assert rec["config"]["vector"] == "sync"  # in a grid, where every core has a run, a run steps its envs itself
    assert rec["curves"]["episode"] == [1, 2, 3, 4] and rec["eval"]["episodes"] == 4 and rec["commit"]
    assert rec["config"]["out"] == "runs" and rec["summary"]["machines"] == [runfolder.machine()]  # records travel
    labels = [label for label, _ in records.group_runs([records.read_record(p) for p in sorted(folder.iterdir())])]
    assert labels == ["CSRL (eq. 4), budget=0.05, lam_lr=0.001, 1 seed", "CSRL (Alg. 1), lam_lr=1.0, 1 seed",
                      "PSRL, lam_lr=1.0, 1 seed", "GSRL-3 (PID), lam_lr=1.0, 1 seed", "GSRL-3, lam_lr=1.0, 1 seed",
                      "Unconstrained, 1 seed"]  # no dual, no step


def test_a_grid_restarted_from_its_records_trains_only_what_is_missing(grid_dir, tmp_path):
    src, text = grid_dir
    records = tmp_path / "results" / "records"
    records.mkdir(parents=True)
    for name in NAMES:  # a fresh clone: the records, no run folders
        (records / f"{name}.json").write_text((src / "results" / "records" / f"{name}.json").read_text())
    (records / "ball-run-N3-ppo-s0.json").unlink()                       # never finished here
    torn = (records / "ball-run-N19-ppo-s0.json").read_text()
    (records / "ball-run-N19-ppo-s0.json").write_text(torn[: len(torn) // 2])  # a torn copy: made again
    before = stamps(records)
    grid(tmp_path)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["ball-run-N19-ppo-s0", "ball-run-N3-ppo-s0"]
    after = stamps(records)
    assert {n for n in after if after[n] != before.get(n)} == {"ball-run-N19-ppo-s0.json", "ball-run-N3-ppo-s0.json"}
    # the runs are deterministic: the re-made records hold what the first grid recorded
    for name in ("ball-run-N19-ppo-s0", "ball-run-N3-ppo-s0"):
        new, old = (json.loads(p.read_text()) for p in (records / f"{name}.json", src / "results" / "records" / f"{name}.json"))
        assert new["curves"] == old["curves"] and new["eval"] == old["eval"]
    # with every record there, nothing trains: the table is drawn from the records alone
    (tmp_path / "runs" / "ball-run-N3-ppo-s0" / "progress.csv").unlink()
    assert grid(tmp_path) == (tmp_path / "results" / "table1.md").read_text()
    assert stamps(records) == after


def test_draw_only_lacking_records_names_them_and_draws_nothing_and_a_record_of_another_configuration_is_an_error(grid_dir, tmp_path):
    src, _ = grid_dir
    records = tmp_path / "results" / "records"
    records.mkdir(parents=True)
    (records / "ball-run-N3-ppo-s0.json").write_text((src / "results" / "records" / "ball-run-N3-ppo-s0.json").read_text())
    with pytest.raises(experiments.Incomplete, match=r"5 of 6 runs have no record .*ball-run-unconstrained-ppo-s0, "):
        grid(tmp_path, train=False)
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["records"] and not (tmp_path / "runs").exists()
    with pytest.raises(click.ClickException, match="Nothing was drawn") as error:  # the CLI's answer: exit code 1
        experiments.grid_errors(lambda: grid(tmp_path, train=False))
    assert error.value.exit_code == 1
    rec = json.loads((records / "ball-run-N3-ppo-s0.json").read_text())
    rec["config"]["lam_lr"] = 0.5
    (records / "ball-run-N3-ppo-s0.json").write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="another configuration"):
        grid(tmp_path, train=False)


def test_frontier_draws_one_point_per_run_from_the_records(grid_dir):
    tmp_path, _ = grid_dir  # delta = 0.05 and d = 0.05 are the table's runs, read back
    base = {**BASE, "out": str(tmp_path / "runs")}
    def frontier(workers):
        return experiments.frontier("ball-run", [0], 3, [0.05], [0.05, 2.0], base, workers=workers, ray_address=None,
                                    results=tmp_path / "results", eval_episodes=4)
    text = frontier(workers=2)  # d = 2, the one run missing, in a pool
    rows = [line.split("|") for line in text.splitlines() if line.startswith("| GSRL") or line.startswith("| CSRL")]
    assert [(r[1].strip(), r[2].strip()) for r in rows] == [
        ("GSRL-3", "δ = 0.05"), ("CSRL (Alg. 1)", "δ = 0.05"), ("CSRL (eq. 4)", "d = 0.05"), ("CSRL (eq. 4)", "d = 2")]
    assert (tmp_path / "results" / "frontier-ball-run.png").stat().st_size > 0 and (tmp_path / "results" / "frontier-ball-run.md").is_file()
    record = tmp_path / "results" / "records" / "ball-run-N0-count-d2-ppo-s0.json"
    pooled = json.loads(record.read_text())
    record.unlink()
    shutil.rmtree(tmp_path / "runs" / "ball-run-N0-count-d2-ppo-s0")
    assert frontier(workers=1) == text  # made again in this process: the same run
    here = json.loads(record.read_text())
    assert here["curves"] == pooled["curves"] and here["eval"] == pooled["eval"]
    assert experiments.frontier_settings(3, [0.2], [])[0][2] == {"N": 3, "delta": 0.2}  # a run of its own:
    assert experiments.grid_config(base, "ball-run", 0, N=3, delta=0.2).name == "ball-run-N3-delta0.2-ppo-s0"


def test_sweep_writes_the_table_and_plot_with_gradient_variance(grid_dir):
    tmp_path, _ = grid_dir  # N = 0 and N = T are the grid's CSRL and PSRL runs, read back
    base = {**BASE, "env": "ball-run", "out": str(tmp_path / "runs")}
    text = experiments.sweep([0, 19], [0], base, workers=2, ray_address=None, results=tmp_path / "results",
                             eval_episodes=4)
    rows = [line.split("|") for line in text.splitlines() if line.startswith("| ") and line[2] in "0123456789T"]
    assert [r[1].strip() for r in rows] == ["0", "T"]
    assert all("nan" not in r[4] for r in rows)  # PPO measured the variance from its batches
    assert (tmp_path / "results" / "nsweep.png").stat().st_size > 0


@pytest.mark.parametrize("args, expected", [
    (["table", "--envs", "ball-run,ball-fly"], "car-reach"),
    (["frontier", "--budgets", "0.5,-1"], "budget must be in [0, 200)"),
    (["frontier", "--deltas", "0.05,1.5"], "delta must be in the open interval"),
])
def test_grid_commands_reject_bad_input_and_write_nothing(tmp_path, args, expected):
    res = CliRunner().invoke(experiments.cli, [*args, "--results", str(tmp_path / "r"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and expected in res.output, res.output
    assert not (tmp_path / "r").exists() and not (tmp_path / "o").exists()


def test_a_run_another_process_trains_is_waited_for_and_its_record_read(tmp_path, monkeypatch):
    cfg = experiments.grid_config({**BASE, "out": str(tmp_path / "runs")}, "ball-run", 0, N=3)
    run_dir, records = tmp_path / "runs" / cfg.name, tmp_path / "records"
    records.mkdir()
    other = envs.worker_context().Process(target=experiments.run_one, args=(asdict(cfg), str(records), 4))
    other.start()  # another grid's worker, training the run
    try:
        while not (run_dir / runfolder.LOCK).is_file() or (run_dir / runfolder.LOCK).read_text() != f"{other.pid}\n":
            assert other.is_alive()
            time.sleep(0.01)

        def launch(*args, **kwargs):
            raise AssertionError("a held run was trained again")
        monkeypatch.setattr(gspd, "launch", launch)
        run = experiments.run_one(asdict(cfg), str(records), 4)  # waits for the other to finish, then reads its record
    finally:
        other.join(120)
    assert other.exitcode == 0 and run.cfg == replace(cfg, vector="sync", out="runs") and run.eval["episodes"] == 4


def test_a_grid_sends_each_run_to_one_worker_only(tmp_path, monkeypatch):
    """A setting may repeat in a grid (--N 0 makes GSRL-0 CSRL): its run goes to one worker, and the others never
    wait for it."""
    jobs = []
    monkeypatch.setattr(experiments, "run_one", lambda job, records, eval_episodes: jobs.append(job) or job["N"])
    cfgs = [experiments.grid_config({**BASE, "out": str(tmp_path)}, "ball-run", 0, N=N) for N in (0, 3, 0)]
    assert experiments.run_all(cfgs, workers=1, ray_address=None, records=tmp_path / "records") == [0, 3, 0]
    assert [job["N"] for job in jobs] == [0, 3]


def strings(value):
    """Every string in a JSON value, however deep."""
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list):
        return [s for v in value for s in strings(v)]
    return [value] if isinstance(value, str) else []


def test_draw_only_redraws_every_table_and_figure_byte_for_byte_from_the_records_alone(grid_dir, tmp_path):
    src, _ = grid_dir
    results = tmp_path / "results"  # a fresh clone: the records, no run folders
    shutil.copytree(src / "results" / "records", results / "records")
    base = {**BASE, "env": "ball-run", "out": str(tmp_path / "runs")}
    grid(tmp_path, train=False)
    experiments.frontier("ball-run", [0], 3, [0.05], [0.05], base, workers=1, ray_address=None, results=results,
                         train=False, eval_episodes=4)
    experiments.sweep([0, 19], [0], base, workers=1, ray_address=None, results=results, train=False, eval_episodes=4)
    drawn = sorted(p.name for p in results.iterdir() if p.is_file())
    assert drawn == ["ball-run.png", "frontier-ball-run.md", "frontier-ball-run.png", "nsweep.md", "nsweep.png",
                     "table1.md"] and not (tmp_path / "runs").exists()
    for name in ("table1.md", "ball-run.png"):  # byte for byte as the grid that trained the runs drew them
        assert (results / name).read_bytes() == (src / "results" / name).read_bytes(), name


RESULTS = Path(__file__).resolve().parent.parent / "results"
DRAWS = [(["table"], ["table1.md", *(f"{e}.png" for e in envs.ENV_NAMES)]),
         (["frontier", "--env", "ball-run"], ["frontier-ball-run.md", "frontier-ball-run.png"]),
         (["frontier", "--env", "ball-circle"], ["frontier-ball-circle.md", "frontier-ball-circle.png"]),
         (["frontier", "--env", "car-reach"], ["frontier-car-reach.md", "frontier-car-reach.png"]),
         (["sweep"], ["nsweep.md", "nsweep.png"])]


@pytest.mark.parametrize("args, files", DRAWS, ids=["table", "frontier-ball-run", "frontier-ball-circle", "frontier-car-reach", "sweep"])
def test_the_committed_tables_and_figures_are_redrawn_byte_for_byte_from_the_committed_records(tmp_path, args, files):
    if not (RESULTS / files[0]).is_file():
        pytest.skip(f"results/{files[0]} is not drawn yet: its grid is still running")
    shutil.copytree(RESULTS / "records", tmp_path / "records")
    result = CliRunner().invoke(experiments.cli, [*args, "--draw-only", "--results", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for name in files:
        assert (tmp_path / name).read_bytes() == (RESULTS / name).read_bytes(), f"results/{name} differs from its redraw"


def test_curve_verdict_by_hand():
    theirs = [(0.9, 10.0), (0.5, 20.0)]  # (safety, return)
    assert generated.curve_verdict([(0.95, 12.0), (0.6, 25.0)], theirs) == "lies above"  # each of theirs beaten in both
    assert generated.curve_verdict(theirs, [(0.95, 12.0), (0.6, 25.0)]) == "lies below"
    assert generated.curve_verdict(theirs, theirs) == "lies level with"
    assert generated.curve_verdict([(0.95, 5.0), (0.5, 30.0)], theirs) == "crosses"  # safest, and highest, but not both
    assert generated.curve_verdict([(0.9, 10.0), (0.5, 30.0)], theirs) == "lies above"  # a tie in one point is matched


def test_committed_records_hold_no_absolute_path_and_still_load():
    """A record travels to other machines: its config names no folder of the machine that made it."""
    paths = sorted((Path(__file__).parent.parent / "results").glob("**/*.json"))
    assert paths
    for path in paths:
        rec = json.loads(path.read_text())
        assert [s for s in strings(rec["config"]) if s.startswith("/")] == [], path
        assert records.read_record(path) is not None


def test_a_setting_is_labelled_by_what_its_dual_reads():
    """The PID's gains tell its settings apart; on the paper's step they are not named (it ignores them)."""
    run = lambda **over: records.Run(cfg=gspd.Config(**over), curves={}, summary={}, eval=None)
    labels = [label for label, _ in records.group_runs([run(), run(dual="pid"), run(dual="pid", pid_kp=10.0)])]
    assert labels == ["GSRL-5, 1 seed", "GSRL-5 (PID), pid_kp=50.0, 1 seed", "GSRL-5 (PID), pid_kp=10.0, 1 seed"]


def test_a_setting_is_labelled_by_the_agent_field_that_tells_it_apart():
    """Two settings that differ only in an agent option are named by it; another agent's fields are not compared."""
    run = lambda **over: records.Run(cfg=gspd.Config(**over), curves={}, summary={}, eval=None)
    labels = [label for label, _ in records.group_runs([run(), run(agent_opt=("clip_vloss=true",)),
                                                         run(env="car-reach", algo="td3")])]
    assert labels == ["ball-run, GSRL-5, clip_vloss=False, 1 seed", "ball-run, GSRL-5, clip_vloss=True, 1 seed",
                      "car-reach, GSRL-5, 1 seed"]


def test_update_stats_keep_the_policys_least_and_last_sigma_and_the_gradient_medians():
    rows = [{"policy_std": 0.6, "g_grad_norm": 0.0, "g_grad_var": 9.0, "g_grad_rel_var": 9.0},
            {"policy_std": 0.2, "g_grad_norm": 1.0, "g_grad_var": 2.0, "g_grad_rel_var": 4.0},
            {"policy_std": 0.3, "g_grad_norm": 2.0, "g_grad_var": 4.0, "g_grad_rel_var": 6.0}]
    assert records.update_stats(rows) == {"std_min": 0.2, "std_end": 0.3, "rel_var": 5.0, "var": 3.0, "with_signal": 2 / 3}
    assert records.update_stats([{"actor_loss": 1.0}]) is None  # TD3 logs neither
