"""docs/table1.md's reading of each task, checked against the records it was written from: every range, count and
"every" in its prose is asserted here, so that a record that changes fails a test instead of leaving a sentence
behind (its tables are generated, tests/test_readme.py)."""
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RECORDS = ROOT / "results" / "b9d0e28" / "records"
SETTINGS = {"unconstrained": "unconstrained", "csrl": "N0", "cmdp": "N0-count", "psrl": "N199", "gsrl": "N5"}


def cell(task: str, setting: str) -> list[dict]:
    """The three seeds' records of one Table 1 cell; the test is skipped while the grid has not made them all."""
    paths = [RECORDS / f"{task}-{SETTINGS[setting]}-ppo-s{seed}.json" for seed in (0, 1, 2)]
    if not all(p.exists() for p in paths):
        pytest.skip(f"{task}'s {setting} records are not all in yet")
    return [json.loads(p.read_text()) for p in paths]


def per_seed(records, get, digits=2):
    return [round(get(r), digits) for r in records]


def span(values):
    return min(values), max(values)


ret, safety = (lambda r: r["summary"]["return_mean"]), (lambda r: r["summary"]["safety_mean"])
det, sto = (lambda r: r["eval"]["safe_rate"]), (lambda r: r["eval"]["stochastic"]["safe_rate"])
cost, lam = (lambda r: r["curves"]["avg_cost"][-1]), (lambda r: r["curves"]["lam"][-1])


def after(record, key, episode):
    return [v for e, v in zip(record["curves"]["episode"], record["curves"][key]) if e >= episode]


def mean(records, get):
    return sum(map(get, records)) / len(records)


def test_ball_run():
    gsrl, csrl, cmdp, psrl = (cell("ball-run", s) for s in ("gsrl", "csrl", "cmdp", "psrl"))
    assert all(safety(g) > safety(c) for g, c in zip(gsrl, csrl))
    assert span(per_seed(gsrl, safety)) == (0.89, 0.96) and span(per_seed(csrl, safety)) == (0.83, 0.85)
    assert (round(mean(gsrl, ret)), round(mean(csrl, ret))) == (401, 417)
    assert round(mean(gsrl, safety), 2) == 0.93 and per_seed(gsrl, safety)[0] == 0.89
    assert all(det(r) == 1.0 for r in gsrl + csrl + cmdp)
    assert span(per_seed(gsrl, sto, 3)) == (0.955, 0.965) and span(per_seed(csrl, sto, 3)) == (0.770, 0.845)
    assert span(per_seed(gsrl, lambda r: r["eval"]["stochastic"]["safe_rate_lower95"])) == (0.92, 0.94)
    assert all(r["eval"]["stochastic"]["safe_rate_lower95"] < 0.95 for r in gsrl)
    assert span(per_seed(cmdp, lam, 0)) == (100, 827)
    assert per_seed(cmdp, cost) == [0.08, 0.51, 0.00]
    assert max(cmdp[2], csrl[2], gsrl[2], key=safety) is cmdp[2] and safety(cmdp[2]) >= 0.99
    assert all(ret(c) < ret(g) for c, g in zip(cmdp, gsrl))
    assert all(r["curves"]["lam"][-1] == pytest.approx(247, abs=2) for r in psrl)


def test_ball_circle():
    gsrl, csrl, cmdp, psrl = (cell("ball-circle", s) for s in ("gsrl", "csrl", "cmdp", "psrl"))
    assert (round(mean(gsrl, ret), 1), round(mean(gsrl, safety), 2)) == (304.5, 0.88)
    assert (round(mean(csrl, ret), 1), round(mean(csrl, safety), 2)) == (300.2, 0.90)
    lows = [round(min(after(r, "avg_safety", 1000)), 2) for r in gsrl + csrl]
    assert span(lows) == (0.63, 0.82) and all(max(after(r, "avg_safety", 1000)) == 1.0 for r in gsrl + csrl)
    assert per_seed(gsrl, safety)[:2] == [0.79, 0.98]
    assert all(r["curves"]["episode"][-60] == 2410 for r in cmdp)
    lams = [v for r in cmdp for v in r["curves"]["lam"][-60:]]
    safeties = [v for r in cmdp for v in r["curves"]["avg_safety"][-60:]]
    assert (round(min(lams)), round(max(lams))) == (0, 177) and span([round(v, 2) for v in safeties]) == (0.77, 1.00)
    assert all(round(cost(r), 2) == 0.0 for r in cmdp) and span(per_seed(cmdp, safety)) == (0.97, 1.00)
    assert round(mean(cmdp, ret), 1) == 167.6 and round(ret(cmdp[2]), 1) == 37.5
    assert span(per_seed(gsrl, sto, 3)) == (0.875, 0.935) and span(per_seed(csrl, sto, 3)) == (0.685, 0.995)
    assert all(sto(r) == 1.0 for r in cmdp) and round(det(gsrl[1]), 2) == 0.80
    assert round(ret(psrl[0]), 1) == -139.8 and max(per_seed(psrl, safety)) <= 0.19


def test_ball_reach():
    unc, gsrl, csrl, cmdp, psrl = (cell("ball-reach", s) for s in ("unconstrained", "gsrl", "csrl", "cmdp", "psrl"))
    assert (round(mean(gsrl, ret), 2), round(mean(gsrl, safety), 2)) == (0.20, 0.93)
    assert (round(mean(csrl, ret), 2), round(mean(csrl, safety), 2)) == (0.42, 0.92) and mean(cmdp, ret) < 0
    goal = lambda r: r["eval"]["stochastic"]["episodes_with_goal"]
    assert span(per_seed(gsrl, goal, 3)) == (0.055, 0.095) and span(per_seed(unc, goal, 3)) == (0.830, 0.885)
    first_safe = [next(e for e, v in zip(r["curves"]["episode"], r["curves"]["avg_safety"]) if v >= 0.95 and e > 100) for r in gsrl]
    assert span(first_safe) == (1190, 2220)
    slopes = []
    for r in gsrl:
        e, lams = r["curves"]["episode"], r["curves"]["lam"]
        i, j = e.index(310), e.index(1510)
        slopes.append(round((lams[j] - lams[i]) / (e[j] - e[i]), 2))
    assert span(slopes) == (0.06, 0.07) and span(per_seed(gsrl, lam, 0)) == (134, 214)
    assert span([round(max(r["curves"]["avg_return"]), 1) for r in gsrl]) == (1.7, 3.4)
    assert span(per_seed(cmdp, lam, 0)) == (977, 1175)
    bounds = [r["eval"][k]["safe_rate_lower95"] if k else r["eval"]["safe_rate_lower95"]
              for r in gsrl + csrl + cmdp + psrl for k in ("", "stochastic")]
    assert max(bounds) < 0.95
    assert all(r["curves"]["lam"][-1] == pytest.approx(244, abs=2) for r in psrl) and span(per_seed(psrl, safety)) == (0.21, 0.35)


def test_how_far_the_grid_went():
    """The page's header (and the README's and docs/learner.md's words for it): 56 of the 90 runs, ball-run, ball-circle and ball-reach complete, car-run 11 of 15."""
    names = [p.name for p in RECORDS.glob("*.json")]
    per_task = {task: sum(n.startswith(task + "-") for n in names) for task in ("ball-run", "ball-circle", "ball-reach", "car-run")}
    assert len(names) == 56 and per_task == {"ball-run": 15, "ball-circle": 15, "ball-reach": 15, "car-run": 11}
    read = lambda name: " ".join((ROOT / name).read_text().split())
    assert "Its grid made 56 of the 90 runs, ball-run, ball-circle and ball-reach complete and car-run 11 of 15" in read("docs/table1.md")
    assert ("56 of Table 1's 90 records, ball-run, ball-circle and ball-reach complete, car-run 11 of 15" in read("docs/learner.md")
            and "has 56 of Table 1's records" in read("docs/learner.md") and "has 56 of Table 1's 90 records" in read("README.md"))
