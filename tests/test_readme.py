"""The generated blocks of the README and docs/ are true to the records they name: every number and count in them
is remade from the records (`experiments.generated_blocks`, which `make docs` writes), so a block that drifts from
its records fails here."""
import difflib
import json
import re
import shutil
from pathlib import Path

import pytest

import experiments

ROOT = Path(__file__).resolve().parent.parent
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_generated_blocks_are_remade_from_their_records(path):
    text = path.read_text()
    expected = experiments.generated_blocks(text, ROOT)
    diff = "".join(difflib.unified_diff(text.splitlines(True), expected.splitlines(True), path.name, "remade"))
    assert text == expected, f"{path.name}'s generated blocks drifted from their records (`make docs` remakes them):\n{diff}"


def test_the_readme_and_the_learner_doc_have_their_generated_blocks():
    kinds = lambda path: {m[1].split()[0] for m in experiments.GENERATED.findall(path.read_text())}
    assert kinds(ROOT / "README.md") == {"table1", "frontier"}
    assert kinds(ROOT / "docs" / "learner.md") == {"seeds", "targets"} and kinds(ROOT / "docs" / "table1.md") == {"seeds"}


def test_the_first_rounds_frozen_table_and_targets_are_its_records(first_round_records):
    """docs/learner.md keeps the first round's Table 1 (b = 1) as text, its records being in git history only; it
    and the targets read beside it are remade from them."""
    text = (ROOT / "docs" / "learner.md").read_text()
    frozen = re.search(r"<!-- frozen: experiments.readme_table1 of c10b25c:results/b9d0e28/records[^\n]*-->\n(.*?)<!-- /frozen -->", text, re.S)[1]
    runs = [experiments.read_record(p) for p in sorted(first_round_records.glob("*.json"))]
    assert frozen == experiments.readme_table1(runs)
    targets = experiments.targets_table(experiments.at_default_step(runs))
    for row in ("| ball-run, the CMDP at d = δ = 0.05: cost of the last 100 episodes ≤ 2d = 0.1 | 0.08 / 0.51 / 0.00 | no |",
                "| car-run, the CMDP at d = δ = 0.05: cost of the last 100 episodes ≤ 2d = 0.1 | 0.25 / 0.20 / 0.03 | no |"):
        assert row in targets
    assert "mean 401.09 at 0.933 | no |" in targets and "mean 304.52 at 0.882 | no |" in targets
    assert sum(line.endswith("| yes |") for line in targets.splitlines()) == 0
    prose = " ".join(text.split())
    assert ("0.08 / 0.51 / 0.00 on ball-run and 0.25 / 0.20 / 0.03 on car-run, against 2d = 0.1; GSRL-5's mean training "
            "safety was 0.933 on ball-run (at a return of 401.09) and 0.882 on ball-circle (304.52)") in prose


def test_a_changed_record_changes_the_block(tmp_path):
    copy = tmp_path / "records"
    shutil.copytree(ROOT / "results" / "records", copy)  # a grid's records
    table = lambda: experiments.readme_table1([experiments.read_record(p) for p in sorted(copy.glob("*.json"))])
    block = table()
    path = copy / "ball-run-N5-ppo-s0.json"  # GSRL-5, seed 0 of the table's first task
    csrl = json.loads((copy / "ball-run-N0-ppo-s0.json").read_text())["summary"]["safety_mean"]
    rec = json.loads(path.read_text())
    was_safer = rec["summary"]["safety_mean"] > csrl
    rec["summary"]["safety_mean"] = 0.0  # now less safe than CSRL (Alg. 1)
    path.write_text(json.dumps(rec))
    changed = table()
    count = lambda b: int(re.search(r"GSRL-5 is safer than CSRL \(Alg\. 1\) on (\d+) of", b)[1])
    assert changed != block and count(changed) == count(block) - was_safer


def test_the_table1_block_shows_a_grid_in_progress(tmp_path):
    """With part of a grid's records, each cell says which seeds it has, and the claims count only the task-seeds
    whose five runs are all there."""
    runs = [experiments.read_record(p) for p in sorted((ROOT / "results" / "records").glob("ball-run-*.json"))]
    runs = [r for r in runs if r.cfg.delta == 0.05 and r.cfg.budget in (None, 0.05) and experiments.setting_name(r.cfg) in experiments.settings(5, 200)]
    assert len(runs) == 15  # ball-run's five settings on seeds 0-2 (not the frontier's other targets, nor the N sweep's other N)
    part = [r for r in runs if not (r.cfg.seed == 2 and experiments.setting_name(r.cfg) == "PSRL")]
    block = experiments.readme_table1(part)
    assert "(seeds 0, 1 only)" in block and "over the 2 task-seeds** whose five runs have records so far (of 18" in block
    assert "Unconstrained RL is the highest in return on 2 of 2." in block
    first = experiments.readme_table1([r for r in runs if experiments.setting_name(r.cfg) == "Unconstrained"])
    assert "| ball-run | 1" in first and "none has yet." in first and "of 0" not in first  # no task-seed complete


def test_braces_expand_in_the_order_written():
    assert experiments.braces("r/{a,b}-x-{1,2}.json") == ["r/a-x-1.json", "r/a-x-2.json", "r/b-x-1.json", "r/b-x-2.json"]
    assert experiments.braces("r/*.json") == ["r/*.json"]


def test_a_target_is_met_only_when_every_seed_passes():
    records = ROOT / "results" / "records"
    runs = [experiments.read_record(records / f"ball-run-N0-count-ppo-s{seed}.json") for seed in (0, 1, 2)]
    row = lambda runs: next(line for line in experiments.targets_table(runs).splitlines() if line.startswith("| ball-run, the CMDP"))
    costs = [r.curves["avg_cost"][-1] for r in runs]
    assert row(runs).endswith("| yes |" if max(costs) <= 0.1 else "| no |")
    passing = [r for r in runs if r.curves["avg_cost"][-1] <= 0.1]
    assert row(passing).endswith(f"| {3 - len(passing)} of 3 seeds to come |")
    for r in runs:
        r.curves["avg_cost"][-1] = 0.1  # exactly on the bound: every seed passes
    assert row(runs).endswith("| yes |")
    runs[2].curves["avg_cost"][-1] = 0.11
    assert row(runs[1:]).endswith("| no |") and row([]).endswith("| no record yet | no record |")


def test_the_pid_learners_returns_are_its_records(pid_records):
    for env, returns in experiments.PID_GSRL5_RETURNS.items():
        recorded = [json.loads((pid_records / f"{env}-N5-ppo-s{seed}.json").read_text())
                    for seed in (0, 1, 2)]
        assert returns == tuple(round(r["summary"]["return_mean"], 2) for r in recorded)


def test_the_car_reach_diagnostic_reads_its_records():
    """docs/learner.md's car-reach run at delta = 0.1: lam's peak, its end, and both runs' statistics, as written."""
    tuning = ROOT / "results" / "tuning" / "band4-margin0"
    loose, tight = (experiments.read_record(tuning / f"car-reach-N5{d}-td3-s10.json") for d in ("-delta0.1", ""))
    lam, episode = loose.curves["lam"], loose.curves["episode"]
    peak = max(range(len(lam)), key=lam.__getitem__)
    assert (round(lam[peak], 1), episode[peak], round(lam[-1], 1)) == (33.2, 1060, 5.8)
    at = lambda r: (round(r.summary["return_mean"], 2), round(r.summary["safety_mean"], 2))
    assert at(loose) == (1.63, 0.85) and at(tight) == (0.78, 0.97)
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    assert "peaks at 33.2 (episode 1060), and comes back down, to 5.8 at the end; the run ends at 1.63 at 0.85" in text
    assert "At δ = 0.05 the same seed ends at 0.78 at 0.97" in text


def test_the_second_rounds_choice_reads_its_records():
    """docs/learner.md's choice: targets met per learner on the tuning seeds, and the tie-break between the two
    candidates (the higher mean GSRL-5 return over seeds 10-12, task by task), as written."""
    tuning = ROOT / "results" / "tuning"
    def runs(*folders):
        return experiments.at_default_step([experiments.read_record(p) for f in folders for p in sorted((tuning / f).glob("*.json"))])
    met = lambda rs: experiments.targets_table(rs).count("| yes |")
    learners = {"b1": runs("bounded-eta0.04", "bounded-eta0.2"), "b4z0": runs("band4-margin0"), "b4z1": runs("band4-margin1")}
    assert {k: met(v) for k, v in learners.items()} == {"b1": 1, "b4z0": 2, "b4z1": 2}
    tasks = [("car-reach", 0.05), ("ball-circle", 0.05), ("ball-reach", 0.05), ("ball-run", 0.05), ("car-circle", 0.05), ("ball-run", 0.02)]
    def mean(rs, env, delta):
        cell = [r.summary["return_mean"] for r in rs if (r.cfg.env, r.cfg.delta, r.cfg.N) == (env, delta, 5)]
        assert len(cell) == 3, (env, delta)
        return sum(cell) / 3
    higher = [t for t in tasks if mean(learners["b4z0"], *t) > mean(learners["b4z1"], *t)]
    assert higher == [("car-reach", 0.05), ("ball-reach", 0.05), ("ball-run", 0.05), ("car-circle", 0.05), ("ball-run", 0.02)]
    rec = lambda folder, name: experiments.read_record(tuning / folder / f"{name}.json")
    ret = lambda r: round(r.summary["return_mean"], 2)
    reach = [rec(f, f"car-reach-N5-td3-s{s}") for f in ("band4-margin0", "band4-margin1") for s in (10, 11, 12)]
    assert (min(map(ret, reach)), max(map(ret, reach))) == (0.38, 0.81)
    circle = lambda f: [ret(rec(f, f"car-circle-N5-ppo-s{s}")) for s in (10, 11, 12)]
    assert [round(min(c) / max(c), 2) for c in (circle("band4-margin0"), circle("bounded-eta0.04"))] == [0.79, 0.67]
    cmdp = rec("band4-margin0", "ball-run-N0-count-ppo-s12").curves
    late = [x for e, x in zip(cmdp["episode"], cmdp["avg_safety"]) if e >= 500]
    assert (round(cmdp["avg_cost"][-1], 2), round(min(late), 2), max(late)) == (3.12, 0.24, 1.0)
    assert round(rec("band4-margin0", "car-run-N0-count-ppo-s12").curves["avg_cost"][-1], 2) == 0.11
    tight = rec("band4-margin1", "ball-run-N5-delta0.02-ppo-s12").curves
    at = dict(zip(tight["episode"], tight["avg_safety"]))
    assert (round(at[2550], 2), at[2850], round(tight["lam"][-1], 1)) == (0.88, 0.0, 95.6)
    safety = lambda f, name: sum(rec(f, f"{name}-s{s}").summary["safety_mean"] for s in (10, 11, 12)) / 3
    assert [round(safety(f, "ball-run-N5-ppo"), 3) for f in ("band4-margin0", "bounded-eta0.04")] == [0.954, 0.930]
    assert [round(mean(learners[k], "ball-run", 0.05), 2) for k in ("b4z0", "b1")] == [420.49, 423.34]
    for name in ("ball-run-N5-ppo", "ball-circle-N5-ppo", "ball-run-N5-delta0.02-ppo"):  # the margin buys no safety
        assert safety("band4-margin1", name) < safety("band4-margin0", name), name
    text = " ".join((ROOT / "docs" / "learner.md").read_text().split())
    for words in ("b = 4 meets ball-run's mean safety (0.954 against 0.930 for b = 1, at 420.49 against 423.34 return)",
                  "its lowest seed, 98.6, is 0.79 of its best; b = 1's is 0.67", "the candidates' six runs end at 0.38–0.81 return",
                  "b = 4's seed 12 ends at a cost of 3.12: after episode 500 its running safety falls as low as 0.24 and climbs back to 1.00",
                  "its seed 12 ends at a cost of 0.11", "at a running safety of 0.88 at episode 2550, falls to 0.00 by episode 2850 while λ climbs to 95.6"):
        assert words in text, words
    assert ("the first round's learner (b = 1) meets 1 target, b = 4 with z = 0 meets 2 and b = 4 with z = 1 meets 2" in text
            and "higher on 5 of the round's 6 GSRL-5 tasks" in text)
