"""The generated blocks of the README and docs/ are true to the records they name: every number and count in them
is remade from the records (`generated.generated_blocks`, which `make docs` writes), so a block that drifts from
its records fails here."""
import difflib
import re
import statistics
from pathlib import Path

import pytest
from dataclasses import replace

import config
import experiments
import generated
import records

ROOT = Path(__file__).resolve().parent.parent
FILES = [ROOT / "README.md", ROOT / "results" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_generated_blocks_are_remade_from_their_records(path):
    text = path.read_text()
    expected = generated.generated_blocks(text, ROOT)
    diff = "".join(difflib.unified_diff(text.splitlines(True), expected.splitlines(True), path.name, "remade"))
    assert text == expected, f"{path.name}'s generated blocks drifted from their records (`make docs` remakes them):\n{diff}"


def test_the_readme_and_the_docs_have_their_generated_blocks():
    """Table 1's block and the paper's points on the three frontiers are in the README, the frontiers and the N sweep
    in docs/frontiers.md, the per-task claims and tables in docs/table1.md, the study's tables and targets in
    docs/learner.md and the grid's compute in results/README, each remade from its records as they land."""
    blocks = lambda path: [m[1] for m in generated.GENERATED.findall(path.read_text())]
    assert blocks(ROOT / "README.md") == ["table1", "paper on the frontiers"]
    assert blocks(ROOT / "docs" / "frontiers.md") == [f"frontier of {env}" for env in experiments.FRONTIERS] + ["sweep"]
    assert blocks(ROOT / "results" / "README.md") == ["compute"]
    table1 = blocks(ROOT / "docs" / "table1.md")
    assert table1 == ["claims", *["seeds"] * 6] and {m[1].split()[0] for m in generated.GENERATED.findall((ROOT / "docs" / "learner.md").read_text())} == {"seeds", "targets"}


def fake(env, setting, seed, ret, safety, det=1.0, sto=0.9, cost=0.0):
    """A made-up record of one run, for the renderers: `setting` is one of Table 1's, the numbers are given."""
    ev = lambda rate: {"episodes": 200, "return_mean": ret, "cost_mean": cost, "safe_rate": rate, "safe_rate_lower95": rate - 0.05, "target": 0.95}
    cfg = experiments.grid_config({}, env, seed, **experiments.settings(5, 200)[setting])
    return records.Run(cfg, {"avg_cost": [cost]}, {"return_mean": ret, "safety_mean": safety, "machines": []},
                           {**ev(det), "stochastic": ev(sto)}, None, "abc1234")


GRID = [fake("ball-run", setting, seed, ret + seed, safety) for setting, ret, safety in
        (("Unconstrained", 1500.0, 0.0), ("CSRL (Alg. 1)", 420.0, 0.86), ("CSRL (eq. 4)", 300.0, 0.97),
         ("PSRL", 1400.0, 0.0), ("GSRL-5", 410.0, 0.96), ("GSRL-5 (PID)", 400.0, 0.97)) for seed in (0, 1, 2)]
CLAIM = "| GSRL-5 is safer than CSRL (Alg. 1) | "


def test_a_changed_record_changes_the_block():
    block = generated.readme_table1(GRID)
    assert CLAIM + "3 of 3 | 0 of 3 (3 equal) | 0 of 3 (3 equal) |" in block  # both evaluations tie, at 1.0 and 0.9
    assert "The 18 records were made by commit `abc1234`." in block
    assert block.startswith(generated.LEGEND) and all(term in generated.LEGEND for term in ("over-safe", "low", "±", "only"))
    assert generated.VERDICT_RULE in block and "- GSRL-5 is safer than CSRL (Alg. 1): the records weaken it (training 3 of 3" in block
    changed = [fake("ball-run", "GSRL-5", 0, 410.0, 0.5) if (r.cfg.seed, records.setting_name(r.cfg)) == (0, "GSRL-5") else r for r in GRID]
    assert CLAIM + "2 of 3 |" in generated.readme_table1(changed)  # seed 0 is now less safe than CSRL (Alg. 1)


def test_the_compute_block_sums_each_tasks_training_time_by_hand():
    runs = [replace(r, summary={**r.summary, "wall_time_s": t}) for r, t in zip(GRID[:3], (100.0, 200.0, 3300.0))]
    td3 = replace(fake("car-reach", "GSRL-5", 0, 1.0, 0.9), summary={"wall_time_s": 7200.0})
    assert generated.compute_table([*runs, td3]).splitlines()[2:] == [
        "| ball-run, PPO | 3 | 100–3300 s | 1.0 h |", "| car-reach, TD3 | 1 | 7200–7200 s | 2.0 h |", "| all | 4 | 100–7200 s | 3.0 h |"]


def test_a_complete_frontier_block_reads_the_curves_and_the_papers_point_by_hand():
    """ball-run's 36 runs, made up: GSRL-5 safer than CSRL (Alg. 1) at every δ and higher in return, the CMDP the
    least safe; the paper's GSRL-5 point (379.93 at 0.87) lies under the safest-to-loosest curve's loose end."""
    def run(over, seed, ret, safety, det, cost=0.0):
        ev = lambda rate: {"episodes": 200, "return_mean": ret, "cost_mean": cost, "safe_rate": rate, "safe_rate_lower95": rate - 0.05, "target": 0.95}
        return records.Run(experiments.grid_config({}, "ball-run", seed, **over), {"avg_cost": [cost + 0.01 * seed]},
                           {"return_mean": ret + seed, "safety_mean": safety}, {**ev(det), "stochastic": ev(safety)}, None, "abc1234")
    shape = {"GSRL-5": lambda d: (300 + 500 * d, 1 - d / 2, 1.0), "CSRL (Alg. 1)": lambda d: (280 + 400 * d, 1 - d, 0.99),
             "CSRL (eq. 4)": lambda d: (420 + d, 0.7, 0.98)}
    runs = [run(over, seed, *shape[method](x), cost=x) for method, x, over in experiments.frontier_settings(5, experiments.DELTAS, experiments.DEFAULT_BUDGETS)
            for seed in (0, 1, 2)]
    block = generated.readme_frontier(runs, "ball-run")
    assert "| δ = 0.2 | 401.00 ± 1.00 at 0.90 ± 0.00 | 361.00 ± 1.00 at 0.80 ± 0.00 | d = 5 | 426.00 ± 1.00 at 0.70 ± 0.00 |" in block
    assert "the safer of GSRL-5 and CSRL (Alg. 1) at δ = 0.2: GSRL-5, 0.1: GSRL-5, 0.05: GSRL-5, 0.02: GSRL-5; the CMDP's safety ranges over 0.70–0.70" in block
    assert "d = 0.05: 0.05 / 0.06 / 0.07; d = 0.5: 0.50 / 0.51 / 0.52" in block
    assert "By the training statistic, GSRL-5's curve (means over seeds) lies above CSRL (Alg. 1)'s and crosses CSRL (eq. 4)'s." in block
    assert ("The paper's GSRL-5 point, 379.93 at 0.87, lies outside this GSRL-5 curve's range of training safety (0.90–0.99) and "
            "under it: its nearest end, δ = 0.2, is safer at 0.90 and makes 401.00") in block
    assert block.endswith("Evaluated deterministically, 12 of 36 policies are safe in every one of their 200 episodes.\n"
                          "Evaluated stochastically, 0 of 36 policies are safe in every one of their 200 episodes.\n")
    lines = generated.paper_on_frontiers(runs).splitlines()
    assert lines[0].startswith("- ball-run: The paper's GSRL-5 point, 379.93 at 0.87, lies outside") and lines[1:] == [
        "- ball-circle: 0 of the frontier's 36 runs have records so far.", "- car-reach: 0 of the frontier's 36 runs have records so far."]


def test_the_sweep_block_names_the_safest_N_and_those_without_a_signal_by_hand():
    def run(N, seed):  # safety peaks at N = 5; N = 50 and T have a window with g_t = 1 in 1 % of their batches
        safety = {0: 0.90, 1: 0.91, 2: 0.92, 5: 0.96, 10: 0.93, 50: 0.10, 199: 0.0}[N] + 0.01 * seed
        return records.Run(experiments.grid_config({}, "ball-run", seed, N=N), {}, {"return_mean": 400.0 - N, "safety_mean": safety},
                           None, {"with_signal": 0.01 if N >= 50 else 1.0})
    runs = [run(N, seed) for N in (0, 1, 2, 5, 10, 50, 199) for seed in (0, 1, 2)]
    block = generated.readme_sweep(runs)
    assert "| 5 | 395.00 ± 0.00 | 0.97 ± 0.01 | 1.00 ± 0.00 |" in block and "| T | 201.00 ± 0.00 |" in block
    assert block.endswith("N = 5 ends the safest (0.97 ± 0.01). For N = 50, T, under 5 % of PPO's batches hold a window with "
                          "g_t = 1, so the constraint gives the policy almost no gradient: training safety 0.11, 0.01 in the mean over seeds.\n")
    partial = generated.readme_sweep([r for r in runs if not (r.cfg.N == 10 and r.cfg.seed == 2)])
    assert "| 10 | 390.00 ± 0.00 | 0.94 ± 0.01 | 1.00 ± 0.00 (seeds 0, 1 only) |" in partial and partial.endswith("20 of the sweep's 21 runs have records so far.\n")
    assert "ends the safest" not in generated.readme_sweep([replace(r, cfg=replace(r.cfg, delta=0.1)) for r in runs])  # another δ is not the sweep


def test_a_claims_verdict_follows_its_stated_rule():
    on = lambda *held: {(f"t{i}", 0): v for i, v in enumerate(held)}  # one measure's task-seeds
    three = lambda a, b, c: {"training": on(*a), "eval det": on(*b), "eval sto": on(*c)}
    assert generated.verdict(three((1, 1, -1), (1, 1, 0), (1, 1, 1))).startswith("the records support it (training 2 of 3;")
    assert generated.verdict(three((1, -1, -1), (0, 0, 0), (-1, -1, -1))).startswith("the records contradict it")
    assert generated.verdict(three((1, 1, 1), (1, -1, -1), (1, 1, 1))).startswith("the records weaken it")


def test_the_claims_per_task_count_each_measure():
    block = generated.claims_by_task(GRID + [fake("car-run", r.cfg and records.setting_name(r.cfg), r.cfg.seed, 1.0, 0.5)
                                             for r in GRID if r.cfg.seed == 0])
    row = next(line for line in block.splitlines() if line.startswith("| GSRL-5 is safer than CSRL (Alg. 1) |"))
    assert block.startswith("| claim (training / eval det / eval sto) | ball-run | car-run |")
    assert row == "| GSRL-5 is safer than CSRL (Alg. 1) | 3 / 0 / 0 of 3 | 0 / 0 / 0 of 1 |"


def test_the_paper_point_is_read_against_the_curve_between_its_two_nearest_deltas():
    curve = [(0.80, 436.0, 6.0, 0.2), (0.86, 422.0, 2.0, 0.1), (0.96, 409.0, 8.0, 0.05), (0.97, 401.0, 14.0, 0.02)]
    said = generated.paper_on_curve("ball-run", curve, "GSRL-5")  # the paper: 379.93 at 0.87
    assert "lies under this GSRL-5 curve: at the paper's safety of 0.87, this GSRL-5 makes 420.70" in said
    assert "between δ = 0.1 and δ = 0.05" in said  # 422 + (409 - 422) * 0.01 / 0.10 = 420.7; stds 2 and 8 < 40.77
    near = [(s, r - 40.0, sd, d) for s, r, sd, d in curve]
    assert "lies on this GSRL-5 curve" in generated.paper_on_curve("ball-run", near, "GSRL-5")  # 0.77 from 380.70, std 8
    safe = curve[2:] + [(0.90, 1.0, 0.0, 0.1)]  # every point safer than the paper's 0.87; the safest one low in return
    assert "outside this GSRL-5 curve's range of training safety (0.90–0.97): the curve cannot be read" in generated.paper_on_curve("ball-run", safe, "GSRL-5")
    high = [(0.90, 400.0, 10.0, 0.2), *curve[2:]]  # the nearest end is safer and 20.07 higher, more than its std
    assert ("outside this GSRL-5 curve's range of training safety (0.90–0.97) and under it: its nearest end, δ = 0.2, is "
            "safer at 0.90 and makes 400.00, more than the paper by more than its return std over seeds (10.00).") in generated.paper_on_curve("ball-run", high, "GSRL-5")
    assert "cannot be read" in generated.paper_on_curve("ball-run", [(0.90, 385.0, 10.0, 0.2), *curve[2:]], "GSRL-5")  # within its std
    low = [(0.70, 300.0, 10.0, 0.2), (0.80, 350.0, 10.0, 0.1)]  # less safe than the paper and lower in return
    assert "(0.70–0.80) and above it: its nearest end, δ = 0.1, is less safe at 0.80 and makes 350.00, less than" in generated.paper_on_curve("ball-run", low, "GSRL-5")


def test_the_table1_block_shows_a_grid_in_progress():
    """With part of a grid's records, each cell says which seeds it has, and the claims count only the task-seeds
    whose runs are all there."""
    part = [r for r in GRID if not (r.cfg.seed == 2 and records.setting_name(r.cfg) == "PSRL")]
    block = generated.readme_table1(part)
    assert "(seeds 0, 1 only)" in block and "over the 2 task-seeds** whose 6 runs have records so far (of 18" in block
    assert "| Unconstrained RL is the highest in return | 2 of 2 | 2 of 2 | 2 of 2 |" in block
    first = generated.readme_table1([r for r in GRID if records.setting_name(r.cfg) == "Unconstrained"])
    assert "| ball-run | 1" in first and "none has yet." in first and "of 0" not in first  # no task-seed complete


def test_braces_expand_in_the_order_written():
    assert generated.braces("r/{a,b}-x-{1,2}.json") == ["r/a-x-1.json", "r/a-x-2.json", "r/b-x-1.json", "r/b-x-2.json"]
    assert generated.braces("r/*.json") == ["r/*.json"]


def test_a_target_is_met_only_when_every_seed_passes():
    runs = [fake("ball-run", "CSRL (eq. 4)", seed, 350.0, 0.95, cost=c) for seed, c in zip((10, 11, 12), (0.0, 0.1, 0.11))]
    row = lambda runs, what: next(line for line in generated.targets_table(runs).splitlines() if line.startswith(what))
    cost = "| ball-run, the CMDP at d = δ: cost"
    assert row(runs, cost).endswith("| 0.00 / 0.10 / 0.11 | no |")  # 0.1 is on the bound and passes; 0.11 fails
    assert row(runs[:2], cost).endswith("| 1 of 3 seeds not run |") and row(runs[:1] * 3, cost).endswith("| yes |")
    assert row(runs, "| ball-run, the CMDP at d = δ: return ≥ 300").endswith("| yes |")
    collapsed = [fake("ball-run", "CSRL (eq. 4)", 12, 170.0, 0.95)]
    assert row(runs[:2] + collapsed, "| ball-run, CSRL (eq. 4): no collapse").endswith("| 350.0 / 350.0 / 170.0 | no |")
    assert not any(line.startswith("| car-run") for line in generated.targets_table(runs).splitlines())  # no record: no row
    pid = [fake("ball-run", "GSRL-5", seed, 350.0, 0.88) for seed in (10, 11, 12)]
    assert row(pid, "| ball-run, GSRL-5: return ≥ 300 at training safety ≥ 0.87").endswith("| yes |")
    pid = [replace(r, cfg=replace(r.cfg, dual="pid")) for r in pid]
    assert row(pid, "| ball-run, GSRL-5: return ≥ 300 at training safety ≥ 0.90").endswith("| no |")


def test_the_readmes_run_folder_names_every_file_runfolder_keeps():
    """runfolder.py's docstring lists a run folder's files; the README's paragraph on the run folder names each."""
    import runfolder
    kept = re.findall(r"^    (\S+)\s{2,}", runfolder.__doc__, re.M)
    paragraph = next(p for p in (ROOT / "README.md").read_text().split("\n- ") if p.startswith("**The run folder**"))
    assert len(kept) == 7 and [name for name in kept if f"`{name}`" not in paragraph] == []


def test_the_learner_docs_reading_of_the_first_study_cells():
    """docs/learner.md's sentence on the paper's step on ball-run's tuning seeds, checked against their records."""
    rec = lambda cand, seed: records.read_record(ROOT / "results" / "tuning" / cand / f"ball-run-N5-ppo-s{seed}.json")
    low = [rec("sgd-eta0.2", s) for s in (10, 11, 12)]
    high = [rec("sgd-eta1", s) for s in (10, 11, 12)]
    ret, safety = (lambda r: r.summary["return_mean"]), (lambda r: r.summary["safety_mean"])
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert [f"{ret(r):.1f}" for r in low] == ["410.6", "53.0", "-95.5"] and [f"{safety(r):.2f}" for r in low] == ["0.85", "1.00", "1.00"]
    assert [f"{r.curves['lam'][-1]:.1f}" for r in low[1:]] == ["244.3", "13.2"] and min(min(r.curves["lam"][-100:]) for r in low[1:]) > 13  # 100 of 300 points: the last 1000 episodes
    assert (f"{min(map(ret, high)):.1f}–{max(map(ret, high)):.1f} at {min(map(safety, high)):.2f}–{max(map(safety, high)):.2f}"
            == "374.3–416.6 at 0.93–0.98")
    assert ("ball-run's seeds 11 and 12 end at 53.0 and −95.5, both at training safety 1.00, while seed 10 makes 410.6 at "
            "0.85; at η_λ = 1.0 all three hold, 374.3–416.6 at 0.93–0.98") in text


def test_the_learner_docs_step_1_choice_counts_the_targets_from_the_records():
    """Step 1's choice: the targets each candidate meets, and the misses the prose names, counted from the records."""
    tuning = ROOT / "results" / "tuning"
    runs = lambda folder, task="*": [records.read_record(p) for p in sorted((tuning / folder).glob(f"{task}-N5-ppo-s*.json"))]
    def met(folder):
        rows = generated.targets_table(runs(folder)).splitlines()[2:]
        return sum(row.endswith("| yes |") for row in rows), len(rows)
    (high, n), (low, n_low) = met("sgd-eta1"), met("sgd-eta0.2")
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert n == n_low == 6 and f"1.0 meets {high} and 0.2 meets {low}" in text and (high, low) == (4, 3)
    ret = lambda r: r.summary["return_mean"]
    s12 = runs("sgd-eta1", "car-run")[2].summary
    assert f"car-run's seed 12 ends at {s12['return_mean']:.2f}, under 250, at {s12['safety_mean']:.2f}" in text
    low_run = ", ".join(f"{r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}" for r in runs("sgd-eta0.2", "car-run")[::2])
    assert low_run.replace(", ", " and ") in text  # 0.2's two misses of the car-run target
    circle, circle_low = [ret(r) for r in runs("sgd-eta1", "car-circle")], sorted(ret(r) for r in runs("sgd-eta0.2", "car-circle"))
    assert circle[1] < 0.5 * max(circle) and min(circle_low) >= 0.5 * max(circle_low)
    assert (f"car-circle's seed 11 collapses ({circle[1]:.1f} against the best seed's {max(circle):.1f}), where 0.2 holds "
            f"every car-circle seed ({circle_low[0]:.1f}–{circle_low[-1]:.1f})") in text


def test_the_learner_docs_step_3_reads_the_pids_ball_run_records():
    """Step 3's sentences on the PID's ball-run seeds, checked against the records (the I, P, D terms come from the
    run folders' checkpoints, which are not committed)."""
    rec = lambda cand, seed: records.read_record(ROOT / "results" / "tuning" / cand / f"ball-run-N5{cand.startswith('pid') * '-pid'}-ppo-s{seed}.json")
    pid, paper = [rec("pid-kp50-kd100", s) for s in (10, 11, 12)], rec("sgd-eta1", 12)
    at = lambda r: f"{r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}"
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    assert f"Seeds 10 and 11 make {at(pid[0])} and {at(pid[1])}" in text and f"{pid[2].summary['return_mean']:.2f} at the end, at training safety {pid[2].summary['safety_mean']:.2f}" in text
    assert f"held this seed at {paper.summary['return_mean']:.2f}" in text
    c = pid[2].curves
    point = lambda ep: c["episode"].index(ep)
    assert f"{c['avg_return'][0]:.1f} after {c['episode'][0]} episodes, never above {max(c['avg_return']):.1f}" in text
    assert f"to {c['lam'][point(110)]:.1f} by episode 110 at training safety {c['avg_safety'][point(110)]:.2f}" in text
    top = max(range(len(c["lam"])), key=c["lam"].__getitem__)
    above = [e for e, lam in zip(c["episode"], c["lam"]) if lam > 90]
    assert f"to {c['lam'][top]:.1f} at episode {c['episode'][top]} and stays above 90 until episode {above[-1]}" in text
    assert all(e in above for e in c["episode"] if c["episode"][top] <= e <= above[-1])
    lams = sorted(max(r.curves["lam"][-1], 0) for r in records_of("sgd-eta1", "ball-run"))
    assert f"settles at {lams[0]:.0f}–{lams[-1]:.0f} (step 1)" in text


def tuning_records(candidate: str, pattern: str) -> list:
    return [records.read_record(p) for p in sorted((ROOT / "results" / "tuning" / candidate).glob(pattern))]


def records_of(candidate: str, task: str) -> list:
    """A candidate's GSRL-5 PPO records of one task (a glob), in seed order."""
    return tuning_records(candidate, f"{task}-N5-ppo-s*.json")


def reach_records(candidate: str, seeds: str = "*") -> list:
    """A candidate's car-reach records (TD3, GSRL-5 at delta 0.1), in seed order."""
    return tuning_records(candidate, f"car-reach-N5-delta0.1-td3-s{seeds}.json")


def meets_reach(r) -> bool:
    """Step 4's car-reach target: return >= 1.5 at training safety >= 0.85."""
    return r.summary["return_mean"] >= 1.5 and r.summary["safety_mean"] >= 0.85


def span(xs, fmt: str = "{:.1f}") -> str:
    """The least and the greatest of xs, as the docs write a range."""
    return f"{fmt.format(min(xs))}–{fmt.format(max(xs))}"


def test_the_learner_docs_step_4_reads_car_reachs_records():
    """Step 4's choice of TD3's step and its account of the car-reach runs, checked against their records."""
    rec = lambda cand, seed: records.read_record(ROOT / "results" / "tuning" / cand / f"car-reach-N5-delta0.1-td3-s{seed}.json")
    high, low = ([rec(c, s) for s in (10, 11, 12)] for c in ("sgd-eta1", "sgd-eta0.2"))
    at = lambda runs: ", ".join(f"{r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}" for r in runs)
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    assert not any(map(meets_reach, high + low)) and "both steps miss the target, so TD3 keeps η_λ = 1" in text
    assert f"At 1.0 the seeds make {at(high).replace(', 0.44', ' and 0.44')}; at 0.2, {at(low).replace(', 0.52', ' and 0.52')};" in text
    goals = [r.eval["goals_per_episode"] for r in high + low]
    assert f"reach {min(goals):.2f}–{max(goals):.2f} goals per episode" in text and all(r.summary["safety_mean"] > 0.9 for r in high + low)
    c = low[0].curves
    i, j, end = c["episode"].index(610), c["episode"].index(1060), c["episode"].index(2860)
    assert f"seed 10's running return was {c['avg_return'][i]:.2f} at episode 610, at training safety {c['avg_safety'][i]:.2f}" in text
    assert f"(to {c['lam'][j]:.1f} by episode 1060)" in text and f"({c['lam'][end]:.1f} at episode 2860)" in text
    meanwhile = c["avg_safety"][c["episode"].index(460):j]
    assert f"training safety stayed at {min(meanwhile):.2f}–{max(meanwhile):.2f}, under 1 - δ = 0.9" in text
    tops = sorted(max(r.curves["lam"]) for r in high)
    assert f"At 1.0, λ reached {tops[0]:.1f}–{tops[-1]:.1f}" in text


def test_the_learner_docs_step_2_choice_counts_the_targets_from_the_records():
    """Step 2's choice of eta_c and its account of the costs, counted from the CMDP's records."""
    tuning = ROOT / "results" / "tuning"
    runs = lambda folder, task="*": [records.read_record(p) for p in sorted((tuning / folder).glob(f"{task}-N0-count-ppo-s*.json"))
                                     if p.name.startswith(("ball-run", "car-run"))]  # step 2's two tasks
    rows = lambda folder: generated.targets_table(runs(folder)).splitlines()[2:]
    met = lambda folder: sum(row.endswith("| yes |") for row in rows(folder))
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert (met("cmdp-eta0.001"), len(rows("cmdp-eta0.001")), met("cmdp-eta0.01"), len(rows("cmdp-eta0.01"))) == (3, 5, 1, 5)
    ball_01 = [row for row in rows("cmdp-eta0.1") if row.startswith("| ball-run")]
    assert len(ball_01) == 3 and not any(row.endswith("| yes |") for row in ball_01)  # so 0.1 meets at most 5 - 3 = 2 < 3
    assert "0.001 meets 3 (ball-run's return, and no collapse on either task), 0.01 meets 1 (no collapse on car-run)" in text
    assert config.LAM_LR["count"] == 0.001
    cost = lambda r: r.curves["avg_cost"][-1]
    low, mid, high = runs("cmdp-eta0.001"), runs("cmdp-eta0.01"), runs("cmdp-eta0.1", "ball-run")
    assert all(any(cost(r) > 0.1 for r in rs) for rs in (low, mid, high))  # each step misses 2d on some seed
    safety = lambda task: span([r.summary["safety_mean"] for r in low if r.cfg.env == task], '{:.2f}')
    assert (f"at 0.001 the cost of the last 100 episodes is {span([cost(r) for r in low], '{:.2f}')} (training safety "
            f"{safety('ball-run')} on ball-run, {safety('car-run')} on car-run), at 0.01 {span([cost(r) for r in mid], '{:.2f}')}") in text
    assert f"λ ends at {span([r.curves['lam'][-1] for r in high], '{:.1f}')} on ball-run, {span([cost(r) for r in high], '{:.2f}')} there" in text
    ball = [r.summary["return_mean"] for r in mid if r.cfg.env == "ball-run"]
    assert f"loses ball-run's seed 12 ({ball[2]:.1f} against the best seed's {max(ball):.1f})" in text and ball[2] < 0.5 * max(ball)


def test_the_learner_docs_step_5_rule_reads_the_records_and_the_study():
    """Step 5's rule: no record that keeps sigma shows it under 0.22, and the study runs the warm-up it names."""
    import importlib.util
    tuning = ROOT / "results" / "tuning"
    then = ("5cc7dd9", "48ac810", "8dec773", "a9e88f7", "6e92862", "cfe8d7a")  # the commits of the records the rule read
    kept = [r.updates for r in map(records.read_record, sorted(tuning.glob("*/*.json")))
            if r.updates and "std_min" in r.updates and r.commit.removesuffix("+changes") in then]
    assert kept and all(u["std_end"] <= u["std_min"] + 0.01 for u in kept)  # sigma ends within 0.01 of its least
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    for folder, cell, what in (("sgd-eta1", "car-circle-N0-ppo", "car-circle's CSRL seed 11"), ("pid-kp50-kd100", "car-run-N5-pid-ppo", "car-run's PID seed 12")):
        runs = [records.read_record(tuning / folder / f"{cell}-s{seed}.json") for seed in (10, 11, 12)]
        failed = min(runs, key=lambda r: r.summary["return_mean"])
        assert what.endswith(f"seed {failed.cfg.seed}") and f"{what} at {failed.updates['std_end']:.2f}" in text
        assert failed.summary["return_mean"] < 0.55 * max(r.summary["return_mean"] for r in runs)
        assert failed.updates["std_end"] >= min(r.updates["std_end"] for r in runs if r is not failed)
    spec = importlib.util.spec_from_file_location("study", ROOT / "results" / "tuning" / "study.py")
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    warm = study.CANDIDATES["warmup-600"]["lam_warmup"]
    assert warm * 5 == config.Config().episodes and f"in the first {warm} of the {config.Config().episodes} episodes, a fifth" in text
    cells = [(task, setting) for cand, task, setting, *_ in study.ORDER if cand == "warmup-600"]
    assert sorted({task for task, _ in cells}) == ["ball-run", "car-reach"]  # the rest dropped once ball-run decided PPO's part
    source = " ".join((ROOT / "results" / "tuning" / "study.py").read_text().replace("#", " ").split())
    assert "its other PPO cells were dropped from the queue (ball-circle's seed 10 had run by then" in source


def test_the_learner_docs_step_3_reads_the_pids_terms_on_the_other_tasks():
    """Step 3 on car-run and the circles: no collapse, and the I, P, D terms at the end, from the records' summary.dual."""
    runs = {task: tuning_records("pid-kp50-kd100", f"{task}-N5-pid-ppo-s*.json") for task in ("car-run", "ball-circle", "car-circle")}
    flat = [r for rs in runs.values() for r in rs]
    assert len(flat) == 9 and all(min(r.summary["return_mean"] for r in rs) >= 0.5 * max(r.summary["return_mean"] for r in rs) for rs in runs.values())
    circles = [r.summary["safety_mean"] for task in ("ball-circle", "car-circle") for r in runs[task]]
    I, P, D = zip(*(r.summary["dual"]["terms"] for r in flat))
    lam, share = [r.summary["dual"]["lam"] for r in flat], [i / r.summary["dual"]["lam"] for i, r in zip(I, flat)]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    assert f"(training safety {min(circles):.2f}–{max(circles):.2f})" in text and set(D) == {0.0}
    assert f"P lies between {min(P):.2f} and {max(P):.2f}, while λ is {min(lam):.2f}–{max(lam):.2f}" in text
    assert f"the integral carries {100 * min(share):.0f}–{100 * max(share):.0f} % of λ" in text


def test_results_readme_times_make_runs_run_from_the_records():
    """The wall times results/README gives for `make run`'s run, and the README's minutes, are the records'."""
    wall = lambda paths: [records.read_record(p).summary["wall_time_s"] for p in paths]
    tuning = wall(sorted((ROOT / "results" / "tuning").glob("sgd-eta*/ball-run-N5-ppo-s*.json")))
    grid = wall(sorted((ROOT / "results" / "records").glob("ball-run-N5-ppo-s*.json")))
    text = " ".join((ROOT / "results" / "README.md").read_text().split())
    assert f"took {span(tuning, '{:.0f}')} s in the tuning study" in text
    assert len(grid) == 3 and f"and {span(grid, '{:.0f}')} s in Table 1's grid" in text
    assert 120 <= min(tuning + grid) and max(tuning + grid) <= 270  # "about 2 to 4½ minutes"
    assert "about 2 to 4½ minutes" in " ".join((ROOT / "README.md").read_text().split())


def test_results_readme_names_the_commit_of_every_tuning_record():
    """A record names the commit that made it; results/README.md names each of those commits, and the grid's
    records come from one commit."""
    made_by = {records.read_record(p).commit.removesuffix("+changes") for p in (ROOT / "results" / "tuning").glob("*/*.json")}
    text = (ROOT / "results" / "README.md").read_text()
    assert made_by and sorted(c for c in made_by if f"`{c}`" not in text) == []
    grid = {records.read_record(p).commit for p in (ROOT / "results" / "records").glob("*.json")}
    assert len(grid) <= 1 and all(f"in each record's `commit`: `{c}`" in text for c in grid)


def test_the_learner_docs_step_4_reads_csrls_records():
    """Step 4's CSRL (Alg. 1) checks: no collapse but on car-circle, whose seed 11 over-shoots, and ball-run's safety."""
    csrl = {task: tuning_records("sgd-eta1", f"{task}-N0-ppo-s*.json") for task in ("ball-run", "car-run", "ball-circle", "car-circle")}
    ret = lambda r: r.summary["return_mean"]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    assert all(len(rs) == 3 for rs in csrl.values())
    assert [all(ret(r) >= 0.5 * max(map(ret, rs)) for r in rs) for rs in csrl.values()] == [True, True, True, False]
    assert (f"seeds make {span(list(map(ret, csrl['ball-run'])))} on ball-run, {span(list(map(ret, csrl['car-run'])))} on car-run and "
            f"{span(list(map(ret, csrl['ball-circle'])))} on ball-circle") in text
    s11, s12 = csrl["car-circle"][1], csrl["car-circle"][2]
    assert f"seed 11 ends at {ret(s11):.1f} against seed 12's {ret(s12):.1f}" in text and ret(s12) == max(map(ret, csrl["car-circle"]))
    c = s11.curves
    top = max(range(len(c["lam"])), key=c["lam"].__getitem__)
    assert f"λ peaks at {c['lam'][top]:.1f} at episode {c['episode'][top]}, at training safety {c['avg_safety'][top]:.2f}" in text
    after = [i for i, e in enumerate(c["episode"]) if e >= 810]
    assert min(c["avg_safety"][i] for i in after) == 1.0 and c["episode"][after[0]] == 810
    assert f"running returns of {min(c['avg_return'][i] for i in after):.1f}–{max(c['avg_return'][i] for i in after):.1f}" in text
    assert f"to {c['lam'][c['episode'].index(2810)]:.1f} by episode 2810" in text
    ball, gsrl = csrl["ball-run"], records_of("sgd-eta1", "ball-run")
    safety = lambda rs: f"{min(r.summary['safety_mean'] for r in rs):.2f}–{max(r.summary['safety_mean'] for r in rs):.2f}"
    assert f"training safety ends at {safety(ball)}, under 1 - δ, with λ at {span([r.curves['lam'][-1] for r in ball])}" in text
    assert f"where GSRL-5 ends at {safety(gsrl)}" in text and max(r.summary["safety_mean"] for r in ball) < 0.95
    assert all(b.curves["lam"][-1] > b.curves["lam"][-11] for b in ball)  # still rising over the last 100 episodes


def test_the_learner_docs_step_4_reads_the_cmdps_circle_records():
    """Step 4's CMDP checks on the circles: no collapse, returns beside GSRL-5's, and the cost over the budget."""
    cmdp = {task: tuning_records("cmdp-eta0.001", f"{task}-N0-count-ppo-s*.json") for task in ("ball-circle", "car-circle")}
    ret = lambda r: r.summary["return_mean"]
    flat = cmdp["ball-circle"] + cmdp["car-circle"]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert len(flat) == 6 and all(min(map(ret, rs)) >= 0.5 * max(map(ret, rs)) for rs in cmdp.values())
    gsrl = [ret(r) for r in records_of("sgd-eta1", "car-circle")]
    assert (f"seeds make {span([ret(r) for r in cmdp['ball-circle']])} on ball-circle and {span([ret(r) for r in cmdp['car-circle']])} "
            f"on car-circle, above GSRL-5's {span(gsrl)} there (step 1), at training safety "
            f"{span([r.summary['safety_mean'] for r in flat], '{:.2f}')}") in text
    assert min(map(ret, cmdp["car-circle"])) > max(gsrl)
    costs = [r.curves["avg_cost"][-1] for r in flat]
    assert f"the cost of the last 100 episodes is {span(costs, '{:.2f}')}, against 2d = 0.1" in text and min(costs) > 0.1


def test_the_learner_docs_step_6_counts_cleanrls_standards_from_the_records():
    """Step 6 on PPO: the targets each standard meets on ball-run and car-run, beside sgd-eta1's."""
    runs = records_of
    met = lambda folder: [row.endswith("| yes |") for row in generated.targets_table(runs(folder, "*-run")).splitlines()[2:]]
    paper, clip, limit = met("sgd-eta1"), met("std-clip-vloss"), met("std-time-limit")
    assert len(paper) == len(clip) == len(limit) == 4 and (sum(clip), sum(limit)) == (3, 4) and clip == paper
    ball = lambda folder: [r.summary["return_mean"] for r in runs(folder, "ball-run")]
    car = lambda folder: runs(folder, "car-run")
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert "meets 3 of the 4 targets on ball-run and car-run, the same 3 as `sgd-eta1`" in text
    assert (f"seed 12 ends at {car('std-clip-vloss')[2].summary['return_mean']:.2f}, under 250, as `sgd-eta1`'s did "
            f"({car('sgd-eta1')[2].summary['return_mean']:.2f})") in text
    assert f"its ball-run seeds make {span(ball('std-clip-vloss'), '{:.2f}')}, under `sgd-eta1`'s {span(ball('sgd-eta1'), '{:.2f}')}" in text
    assert max(ball("std-clip-vloss")) < min(ball("sgd-eta1")) and min(ball("std-clip-vloss")) >= 300
    lim = car("std-time-limit")
    assert (f"{span([r.summary['return_mean'] for r in lim], '{:.2f}')} at training safety "
            f"{min(r.summary['safety_mean'] for r in lim):.2f}–{max(r.summary['safety_mean'] for r in lim):.2f}") in text


def test_the_learner_docs_step_3_reads_the_pids_terms_on_car_reach():
    """Step 3 on TD3: the PID's car-reach seeds, and the I, P, D terms at the end, from the records' summary.dual."""
    runs = tuning_records("pid-kp50-kd100", "car-reach-N5-pid-delta0.1-td3-s*.json")
    assert [r.cfg.seed for r in runs] == [10, 11, 12] and all(r.cfg.agent_config().warmup_steps == 25_000 for r in runs)
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    at = [f"{r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}" for r in runs]
    assert f"the PID makes {at[0]}, {at[1]} and {at[2]}, under the target of 1.5" in text
    assert not any(map(meets_reach, runs))
    duals = [r.summary["dual"] for r in runs]
    assert f"λ is {duals[0]['lam']:.2f}, {duals[1]['lam']:.2f} and {duals[2]['lam']:.2f}" in text
    terms = "; ".join(f"I = {d['terms'][0]:.2f}, P = {d['terms'][1]:.2f} on seed {r.cfg.seed}" for d, r in zip(duals, runs))
    assert f"the terms are {terms}, where P carries half of λ; D is 0 on every seed" in text
    assert all(d["terms"][2] == 0 for d in duals) and all(abs(sum(d["terms"]) - d["lam"]) < 1e-9 for d in duals)
    assert 0.45 <= duals[2]["terms"][1] / duals[2]["lam"] <= 0.55  # "P carries half of lam"


def test_the_learner_docs_item_18_reads_the_random_transitions_records():
    """Item 18: the author's 25 000 random transitions beat 10 000 on car-reach, which meets no target, so 25 000 is
    TD3's default."""
    from agents.td3 import TD3Config
    std, dep = reach_records("std-td3-warmup"), reach_records("sgd-eta1")
    assert TD3Config().warmup_steps == 25_000 and not any(map(meets_reach, dep)) and len(dep) == 3
    assert all(r.cfg.agent_config().warmup_steps == 10_000 for r in dep)
    assert all(r.cfg.agent_config().warmup_steps == 25_000 for r in std)
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    at = [f"{r.summary['return_mean']:.1f} at {r.summary['safety_mean']:.2f}" for r in std]
    assert len(std) == 3 and not any(map(meets_reach, std)) and f"makes {at[0]}, {at[1]} and {at[2]} on seeds 10–12" in text
    assert (f"where 10 000 made {span([r.summary['return_mean'] for r in dep], '{:.2f}').replace('–', ' to ')} at "
            f"{span([r.summary['safety_mean'] for r in dep], '{:.2f}')} (step 4)") in text


def test_the_learner_docs_step_5_reads_the_warm_ups_records():
    """Step 5 on PPO: the warm-up's ball-run seeds, its mechanism at episode 610 and seed 10's lam."""
    folder = ROOT / "results" / "tuning" / "warmup-600"
    runs = [records.read_record(folder / f"ball-run-N5-ppo-s{seed}.json") for seed in (10, 11, 12)]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    rets = [r.summary["return_mean"] for r in runs]
    assert ("ball-run seeds end at " + ", ".join(f"{x:.2f}" for x in rets[:2]) + f" and {rets[2]:.2f} (training safety "
            + ", ".join(f"{r.summary['safety_mean']:.2f}" for r in runs[:2]) + f" and {runs[2].summary['safety_mean']:.2f})") in text
    assert min(rets) < 300 and not any(r.summary["return_mean"] >= 300 and r.summary["safety_mean"] >= 0.87 for r in runs)
    at = [r.curves["episode"].index(610) for r in runs]
    before = [max(lam for e, lam in zip(r.curves["episode"], r.curves["lam"]) if e <= 600) for r in runs]
    assert before == [0.0, 0.0, 0.0] and all(r.curves["avg_safety"][i] == 0.0 for r, i in zip(runs, at))
    assert f"running return is {min(r.curves['avg_return'][i] for r, i in zip(runs, at)):.2f}–{max(r.curves['avg_return'][i] for r, i in zip(runs, at)):.2f} at training safety 0.00" in text
    s10 = runs[0].curves
    assert f"to {s10['lam'][-1]:.1f} on seed 10, which makes no safe episode after the warm-up" in text and max(s10["avg_safety"][at[0]:]) == 0.0
    circle = records.read_record(folder / "ball-circle-N5-ppo-s10.json").summary
    assert f"ball-circle's seed 10 had run: {circle['return_mean']:.1f} at {circle['safety_mean']:.2f}" in text


def test_the_learner_docs_item_17_reads_the_update_rates_record():
    """Item 17: one gradient step per env step answers lam sooner on car-reach but misses the target, so 0.25 stays."""
    from agents.td3 import TD3Config
    author, quarter = reach_records("std-td3-updates"), reach_records("std-td3-warmup", "10")[0]
    assert [r.cfg.seed for r in author] == [10] and author[0].cfg.agent_config().updates_per_step == 1.0
    assert TD3Config().updates_per_step == 0.25 and quarter.cfg.agent_config().updates_per_step == 0.25
    r = author[0]
    assert not meets_reach(r)
    peak = lambda c: max(zip(c["lam"], c["episode"]), key=lambda le: le[0])
    (a, ea), (q, eq) = peak(r.curves), peak(quarter.curves)
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert ea < eq and f"(its peak {a:.1f} at episode {ea}, against {q:.1f} at episode {eq} at one per 4, seed 10)" in text
    assert f"ends at {r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}, under the target" in text
    t, t0 = r.summary["wall_time_s"], quarter.summary["wall_time_s"]
    assert f"in {t / t0:.1f} times the wall time ({t:.0f} s against {t0:.0f} s)" in text


def test_the_learner_docs_close_the_study_with_the_chosen_learners_targets():
    """The closing section: the count of targets met is the generated table's, and car-run's seed 12 as described."""
    doc = (ROOT / "docs" / "learner.md").read_text()
    block = doc[doc.index("### What the chosen learner meets"):doc.index("## Two critics")]
    rows = [line for line in block.splitlines() if line.startswith("| ") and not line.startswith("| target")]
    met = sum(line.endswith("| yes |") for line in rows)
    assert all(line.endswith(("| yes |", "| no |")) for line in rows)  # every seed of every cell has run
    text = " ".join(block.split())
    assert f"It meets {met} of these {len(rows)} targets." in text
    c = records.read_record(ROOT / "results" / "tuning" / "sgd-eta1" / "car-run-N5-ppo-s12.json").curves
    top = max(range(len(c["lam"])), key=c["lam"].__getitem__)
    since = c["episode"].index(110)
    assert (f"λ climbs for {c['episode'][top]} episodes, to {c['lam'][top]:.1f}, while its running training safety averages "
            f"{statistics.fmean(c['avg_safety'][since:top + 1]):.2f} over episodes 110–{c['episode'][top]}, under 1 - δ") in text.replace("−", "-")
    assert f"(training safety {c['avg_safety'][-1]:.2f} at the end, λ still at {c['lam'][-1]:.1f})" in text


def test_the_learner_docs_step_5_reads_the_warm_ups_car_reach_records():
    """Step 5 on TD3: seed 11 misses car-reach's target, λ peaks lower than without the warm-up, and the return at
    episode 610 is higher."""
    warm, base = reach_records("warmup-600"), reach_records("std-td3-warmup")
    assert [r.cfg.seed for r in warm] == [10, 11] and all(r.cfg.agent_config().warmup_steps == 25_000 for r in warm)
    assert meets_reach(warm[0]) and not meets_reach(warm[1])
    text = " ".join((ROOT / "docs" / "learner.md").read_text().replace("−", "-").split())
    at = [f"{r.summary['return_mean']:.2f} at {r.summary['safety_mean']:.2f}" for r in warm]
    assert f"its seeds end at {at[0]} and {at[1]}, so seed 11 misses the target" in text
    peak = lambda runs: span([max(r.curves["lam"]) for r in runs])
    assert f"λ peaks at {peak(warm)}, against `std-td3-warmup`'s {peak(base)}" in text
    at610 = lambda runs, key: [r.curves[key][r.curves["episode"].index(610)] for r in runs]
    assert max(at610(base, "avg_return")) < min(at610(warm, "avg_return"))
    assert (f"at episode 610 the running return is {span(at610(warm, 'avg_return'), '{:.2f}')} (training safety "
            f"{span(at610(warm, 'avg_safety'), '{:.2f}')}), where `std-td3-warmup`'s seeds were at "
            f"{span(at610(base, 'avg_return'), '{:.2f}').replace('–', ' to ')}") in text
    assert f"on `std-td3-warmup`'s {span([r.summary['return_mean'] for r in base], '{:.2f}')} at the end" in text


def test_the_learner_docs_step_7_reads_the_two_standards_records():
    """Step 7: both standards hold ball-run, and ball-circle's seed 10 collapses where sgd-eta1 holds."""
    folder = ROOT / "results" / "tuning" / "std-cleanrl"
    both = {task: [records.read_record(folder / f"{task}-N5-ppo-s{seed}.json") for seed in (10, 11, 12)] for task in ("ball-run", "ball-circle")}
    ret = lambda r: r.summary["return_mean"]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    ball = both["ball-run"]
    assert f"hold ball-run ({min(map(ret, ball)):.1f}–{max(map(ret, ball)):.1f} at training safety {min(r.summary['safety_mean'] for r in ball):.2f}–{max(r.summary['safety_mean'] for r in ball):.2f})" in text
    assert all(ret(r) >= 300 and r.summary["safety_mean"] >= 0.87 for r in ball)
    s10, rest = both["ball-circle"][0], both["ball-circle"][1:]
    paper = [ret(r) for r in records_of("sgd-eta1", "ball-circle")]
    assert ret(s10) < 0.5 * max(map(ret, rest)) and min(paper) >= 0.5 * max(paper)
    assert f"seed 10 collapses: {ret(s10):.1f} against seed 12's {ret(rest[1]):.1f}, where `sgd-eta1`'s seeds hold ({min(paper):.1f}–{max(paper):.1f})" in text
    assert f"seed 10 collapses ({ret(s10):.1f} against {ret(rest[1]):.1f}) and the unclipped learner's seeds hold" in text  # item 12
    assert s10.cfg.window == 100 and s10.curves["avg_safety"][-1] == 1.0 and f"with λ at {s10.curves['lam'][-1]:.1f}" in text
    ends = [r.updates["std_end"] for r in both["ball-circle"]]
    assert ends[0] == max(ends) and f"its σ is the largest of the three ({ends[0]:.2f})" in text


def test_the_learner_docs_step_7_reads_the_time_limits_circle_records():
    """Step 7's second learner, the time limit alone: ball-circle's seed 12 collapses, with the overshoot's shape."""
    folder = ROOT / "results" / "tuning" / "std-time-limit"
    runs = [records.read_record(folder / f"ball-circle-N5-ppo-s{seed}.json") for seed in (10, 11, 12)]
    ret = lambda r: r.summary["return_mean"]
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    s12 = runs[2]
    assert ret(s12) < 0.5 * max(map(ret, runs)) and min(map(ret, records_of("sgd-eta1", "ball-circle"))) >= 0.5 * max(map(ret, records_of("sgd-eta1", "ball-circle")))
    assert f"ball-circle's seeds 10 and 11 ({ret(runs[0]):.1f} and {ret(runs[1]):.1f}) but not seed 12: {ret(s12):.1f}, safe in each of its last 100 episodes with λ at {s12.curves['lam'][-1]:.1f}" in text
    assert s12.curves["avg_safety"][-1] == 1.0 and f"collapses ({ret(s12):.1f} against {max(map(ret, runs)):.1f})" in text  # item 15
    c, at = s12.curves, s12.curves["episode"].index
    assert f"λ reaches {c['lam'][at(310)]:.1f} by episode 310, at training safety {c['avg_safety'][at(310)]:.2f}" in text
    assert max(c["lam"][:at(310) + 1]) == max(c["lam"])  # the peak is by then
    assert (f"({c['avg_return'][at(610)]:.1f} at episode 610, {c['avg_return'][at(2710)]:.1f} at episode 2710, where λ is "
            f"{c['lam'][at(2710)]:.1f})") in text
    car = [records.read_record(folder / f"car-circle-N5-ppo-s{seed}.json") for seed in (10, 11, 12)]
    assert min(map(ret, car)) >= 0.5 * max(map(ret, car))
    assert (f"makes {span([ret(r) for r in car])} at training safety {span([r.summary['safety_mean'] for r in car], '{:.2f}')}, "
            f"over-safe with λ at {span([r.curves['lam'][-1] for r in car])}") in text
    paper = generated.targets_table(records_of("sgd-eta1", "*")).splitlines()[2:]
    missed = [row.split(" | ")[0] for row in paper if not row.endswith("| yes |")]
    assert len(paper) == 6 and missed == ["| car-run, GSRL-5: return ≥ 250 at training safety ≥ 0.93",
                                          "| car-circle, GSRL-5: no collapse (every seed's return ≥ 0.5 × the best seed's)"]
    assert f"which meets {len(paper) - len(missed)} of step 1's 6 targets" in text
    car, circle = records_of("sgd-eta1", "car-run")[2].summary, records_of("sgd-eta1", "car-circle")[1].summary
    assert f"car-run's seed 12 ({car['return_mean']:.2f} at {car['safety_mean']:.2f})" in text and f"seed 11 collapsing ({circle['return_mean']:.1f})" in text
