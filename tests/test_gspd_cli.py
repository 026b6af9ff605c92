"""gspd.py end to end on tiny budgets: the CLI, its errors, its files, resume, eval, and the dual variable."""
import csv
import json
import os
import signal

import pytest
from click.testing import CliRunner

import gspd

TINY = ["--horizon", "20", "--episodes", "8", "--num-envs", "2", "--window", "4", "--no-live"]
TD3_TINY = ["--algo", "td3", "--agent-opt", "warmup_steps=60"]


def run(args, out):
    return CliRunner().invoke(gspd.cli, [*args, "--out", str(out)])


def progress(run_dir):
    """progress.csv without its timing column."""
    with open(run_dir / "progress.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "time"} for row in csv.DictReader(f)]


@pytest.mark.parametrize("algo", [[], TD3_TINY], ids=["ppo", "td3"])
def test_cli_trains_writes_its_files_and_evaluates(tmp_path, algo):
    res = run(["--env", "ball-run", "--N", "5", *TINY, *algo], tmp_path)
    assert res.exit_code == 0, res.output
    name = f"ball-run-N5-{'td3' if algo else 'ppo'}-s0"
    run_dir = tmp_path / name
    assert {p.name for p in run_dir.iterdir()} == {"config.json", "progress.csv", "updates.csv", "checkpoint.pt", "summary.json"}
    rows = progress(run_dir)
    assert [int(r["episode"]) for r in rows] == list(range(1, 9))
    assert int(rows[-1]["steps"]) == 8 * 20
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == 8
    assert "return" in res.output and "safety" in res.output
    # eval: deterministic policy on fresh starts, with the exact lower bound
    res = CliRunner().invoke(gspd.cli, ["eval", str(run_dir), "--episodes", "4"])
    assert res.exit_code == 0, res.output
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["episodes"] == 4 and 0 <= ev["safe_rate_lower95"] <= ev["safe_rate"] <= 1
    assert "95% lower bound" in res.output


def test_presets_name_the_run(tmp_path):
    assert run(["--N", "T", *TINY, "--episodes", "2"], tmp_path).exit_code == 0
    assert json.loads((tmp_path / "ball-run-N19-ppo-s0" / "config.json").read_text())["N"] == 19  # PSRL: N = T-1
    assert run(["--unconstrained", *TINY, "--episodes", "2", "--lam0", "3"], tmp_path).exit_code == 0
    assert {float(r["lam"]) for r in progress(tmp_path / "ball-run-unconstrained-ppo-s0")} == {0.0}
    assert gspd.Config(env="car-reach").algo == "td3" and gspd.Config(env="car-run").algo == "ppo"  # the paper's


def test_a_new_run_never_overwrites_an_old_one(tmp_path):
    assert run([*TINY, "--episodes", "2"], tmp_path).exit_code == 0
    before = (tmp_path / "ball-run-N5-ppo-s0" / "progress.csv").read_text()
    res = run([*TINY, "--episodes", "2"], tmp_path)
    assert res.exit_code == 2 and "--resume" in res.output
    assert (tmp_path / "ball-run-N5-ppo-s0" / "progress.csv").read_text() == before


@pytest.mark.parametrize("args, expected", [
    (["--env", "ball-fly"], "ball-run"),
    (["--N", "-1"], "0..199"),
    (["--N", "200"], "0..199"),
    (["--N", "x"], "integer nor T"),
    (["--delta", "0"], "(0, 1)"),
    (["--delta", "1"], "(0, 1)"),
    (["--horizon", "0"], ">= 1"),
    (["--episodes", "0"], ">= 1"),
    (["--lam-lr", "-0.1"], ">= 0"),
    (["--agent-opt", "bogus=1"], "valid:"),
    (["--dual", "adam"], "'sgd', 'pid'"),
    (["--pid-avg", "1"], "[0, 1)"),
])
def test_bad_input_exits_2_names_the_range_and_writes_nothing(tmp_path, args, expected):
    res = run(args, tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert expected in res.output
    assert not (tmp_path / "out").exists()


def test_resume_and_eval_of_what_is_not_a_run(tmp_path):
    (tmp_path / "empty").mkdir()
    for args in (["--resume", str(tmp_path / "empty")], ["eval", str(tmp_path / "empty")]):
        res = CliRunner().invoke(gspd.cli, args)
        assert res.exit_code == 2 and "empty" in res.output, res.output
    assert list((tmp_path / "empty").iterdir()) == []


@pytest.mark.parametrize("algo", [[], TD3_TINY, ["--dual", "pid", "--pid-kd", "2"]], ids=["ppo", "td3", "ppo-pid"])
def test_sigint_then_resume_equals_an_uninterrupted_run(tmp_path, monkeypatch, algo):
    args = ["--env", "ball-run", *TINY, "--episodes", "12", *algo]
    assert run(args, tmp_path / "straight").exit_code == 0

    report = gspd.Reporter.__call__

    def interrupt_after_two_batches(self, rows):
        report(self, rows)
        if len(rows) == 4:
            os.kill(os.getpid(), signal.SIGINT)  # a real Ctrl-C: the loop ends the batch and saves
    monkeypatch.setattr(gspd.Reporter, "__call__", interrupt_after_two_batches)
    res = run(args, tmp_path / "cut")
    assert res.exit_code == 0 and "Resume with" in res.output, res.output
    (run_dir,) = (tmp_path / "cut").iterdir()
    assert len(progress(run_dir)) == 4 and not (run_dir / "summary.json").exists()

    res = CliRunner().invoke(gspd.cli, ["--resume", str(run_dir)])
    assert res.exit_code == 0, res.output
    assert progress(run_dir) == progress(tmp_path / "straight" / run_dir.name)
    assert (run_dir / "updates.csv").read_text() == (tmp_path / "straight" / run_dir.name / "updates.csv").read_text()


def test_dual_variable_rises_on_unsafe_episodes_and_falls_on_safe_ones():
    """Early ball-run policies often break the speed limit; random car-run episodes stay safe (docs/envs.md §8)."""
    for env, direction in (("ball-run", +1), ("car-run", -1)):
        cfg = gspd.Config(env=env, horizon=200 if env == "ball-run" else 100, episodes=16, num_envs=8,
                          lam0=1.0, lam_lr=0.5)
        rows = gspd.train(cfg)
        first, second = rows[:8], rows[8:]
        assert {row["lam"] for row in first} == {cfg.lam0}  # lam is frozen while a batch of episodes runs
        unsafe = sum(1 - row["safe"] for row in first)
        # one dual step per finished episode: lam moves by lr * (unsafe * (1 - delta) - safe * delta)
        lam = second[0]["lam"]
        assert lam == pytest.approx(cfg.lam0 + cfg.lam_lr * (unsafe * (1 - cfg.delta) - (8 - unsafe) * cfg.delta))
        assert direction * (lam - cfg.lam0) > 0, (env, [row["safe"] for row in first])
