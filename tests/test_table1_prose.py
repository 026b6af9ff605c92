"""docs/table1.md's reading of each task, the walkthrough's of ball-run and of the N sweep, and the README's of
GSRL-5 against its target and of the two frontiers, checked against the records they were written from: every
range, count and "every" in their prose is asserted here, so that a record that changes fails a test instead of
leaving a sentence behind (the tables are generated, tests/test_readme.py)."""
import json
import statistics
from pathlib import Path

import pytest

import gspd

ROOT = Path(__file__).resolve().parent.parent
RECORDS = ROOT / "results" / "records"
SETTINGS = {"unconstrained": "unconstrained", "csrl": "N0", "cmdp": "N0-count", "psrl": "N199", "gsrl": "N5"}


def cell(task: str, setting: str, folder: Path = RECORDS, seeds=(0, 1, 2)) -> list[dict]:
    """The seeds' records of one Table 1 cell in `folder` (today's grid by default; the first round's is the fixture
    first_round_records, tests/conftest.py), or of any other grid run named as its record is (`N5-delta0.2`, `N10`);
    the test is skipped while the grid has not made them all."""
    algo = gspd.Config(env=task).algo  # the paper's: TD3 on car-reach, PPO elsewhere
    paths = [folder / f"{task}-{SETTINGS.get(setting, setting)}-{algo}-s{seed}.json" for seed in seeds]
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
    unc, gsrl, csrl, cmdp, psrl = (cell("ball-run", s) for s in ("unconstrained", "gsrl", "csrl", "cmdp", "psrl"))
    assert all(safety(g) > safety(c) for g, c in zip(gsrl, csrl))
    assert span(per_seed(gsrl, safety)) == (0.94, 0.97) and span(per_seed(csrl, safety)) == (0.84, 0.89)
    assert (round(mean(gsrl, ret), 1), round(mean(csrl, ret), 1), round(mean(gsrl, safety), 3)) == (408.8, 417.8, 0.958)
    assert span(per_seed(gsrl, lam, 0)) == (47, 59) and all(max(r["curves"]["lam"]) - lam(r) < 10 for r in gsrl)
    assert all(r["curves"]["episode"][r["curves"]["lam"].index(max(r["curves"]["lam"]))] >= 2970 for r in csrl)
    assert span(per_seed(csrl, lam, 0)) == (123, 139)
    for r in (gsrl[2], csrl[2]):  # the spell at a running safety of 0.00, and the return meanwhile
        spell = [(e, v, s) for e, v, s in zip(r["curves"]["episode"], r["curves"]["avg_return"], r["curves"]["avg_safety"]) if e >= 1000 and s < 0.5]
        assert min(s for _, _, s in spell) == 0.0 and max(v for _, v, _ in spell) - min(v for _, v, _ in spell) < 15
    assert [min(e for e, s in zip(r["curves"]["episode"], r["curves"]["avg_safety"]) if e >= 1000 and s == 0) for r in (gsrl[2], csrl[2])] == [1340, 1810]
    assert all(min(after(r, "avg_safety", 1000)) > 0 for r in gsrl[:2] + csrl[:2])
    assert all(det(r) == 1.0 for r in gsrl + csrl + cmdp)
    assert span(per_seed(gsrl, sto, 3)) == (0.875, 0.965) and span(per_seed(csrl, sto, 3)) == (0.840, 0.965)
    assert all(r["eval"]["stochastic"]["safe_rate_lower95"] < 0.95 for r in gsrl + csrl)
    assert [round(ret(r), 1) for r in cmdp] == [28.4, 59.8, 413.1]
    assert all(min(v for e, v in zip(r["curves"]["episode"], r["curves"]["avg_return"]) if e <= 180) < 0 for r in cmdp[:2])
    peaks = [(round(max(r["curves"]["lam"])), r["curves"]["episode"][r["curves"]["lam"].index(max(r["curves"]["lam"]))]) for r in cmdp[:2]]
    assert [p for p, _ in peaks] == [244, 227] and all(1470 <= e <= 1490 for _, e in peaks)
    returns_after = []
    for r, first_under_1 in zip(cmdp[:2], (2110, 2750)):
        e, lams = r["curves"]["episode"], r["curves"]["lam"]
        peak = lams.index(max(lams))
        assert e[next(i for i in range(peak, len(e)) if lams[i] < 1)] == first_under_1
        returns_after += after(r, "avg_return", first_under_1)
    assert (round(min(returns_after)), round(max(returns_after))) == (-45, 61)
    assert all(next(v for e, v in zip(r["curves"]["episode"], r["curves"]["avg_return"]) if e == 210) > 1400 for r in unc)
    assert per_seed(cmdp, cost) == [0.00, 0.14, 0.15]
    tuning = json.loads((ROOT / "results" / "tuning" / "band4-margin0" / "ball-run-N0-count-ppo-s12.json").read_text())
    stuck = [v for e, v in zip(tuning["curves"]["episode"], tuning["curves"]["avg_return"]) if 310 <= e <= 2110]
    assert (round(min(stuck)), round(max(stuck)), round(ret(tuning), 1)) == (-181, 167, 368.6)
    assert span(per_seed(psrl, lam, 0)) == (245, 248)


def test_ball_circle():
    gsrl, csrl, cmdp, psrl = (cell("ball-circle", s) for s in ("gsrl", "csrl", "cmdp", "psrl"))
    assert (round(mean(gsrl, safety), 3), round(mean(csrl, safety), 2)) == (0.963, 0.92)
    assert [round(x, 1) for x in (mean(gsrl, ret), statistics.stdev(map(ret, gsrl)), mean(csrl, ret), statistics.stdev(map(ret, csrl)))] == [260.5, 53.6, 275.3, 18.7]
    assert list(zip(per_seed(gsrl, safety), per_seed(csrl, safety))) == [(0.96, 0.86), (0.99, 0.95), (0.94, 0.96)]
    assert min(gsrl, key=ret) is gsrl[1] and round(ret(gsrl[1]), 1) == 202.1
    lows = [round(min(after(r, "avg_safety", 1000)), 2) for r in gsrl + csrl]
    assert span(lows) == (0.62, 0.88) and all(max(after(r, "avg_safety", 1000)) == 1.0 for r in gsrl + csrl)
    assert (round(mean(cmdp, ret), 1), round(statistics.stdev(map(ret, cmdp)), 1), round(mean(cmdp, safety), 2)) == (277.1, 12.0, 0.92)
    assert per_seed(cmdp, cost) == [0.00, 1.04, 0.59] and per_seed(cmdp, lam, 1) == [0.0, 70.7, 43.4]
    assert span(per_seed(gsrl, det, 3)) == (0.915, 0.975) and span(per_seed(csrl, det, 3)) == (0.740, 0.955)
    assert span(per_seed(gsrl, sto, 3)) == (0.865, 0.985) and span(per_seed(csrl, sto, 3)) == (0.720, 0.930)
    certified = [[r["eval"][k]["safe_rate_lower95"] >= 0.95 if k else r["eval"]["safe_rate_lower95"] >= 0.95 for r in rs]
                 for rs in (gsrl, csrl) for k in ("", "stochastic")]
    assert certified == [[False] * 3, [False, True, False], [False] * 3, [False] * 3]
    assert span(per_seed(psrl, safety)) == (0.08, 0.30) and all(lam(r) == pytest.approx(241, abs=1) for r in psrl)


def test_the_first_rounds_cells_the_reading_compares_with(first_round_records):
    """Where the reading sets today's learner beside the first round's (b = 1), the first round's numbers."""
    old = lambda task, setting: cell(task, setting, first_round_records)
    assert span(per_seed(old("ball-run", "cmdp"), ret, 0)) == (369, 383)
    lows = [round(min(after(r, "avg_safety", 1000)), 2) for r in old("ball-circle", "gsrl") + old("ball-circle", "csrl")]
    assert span(lows) == (0.63, 0.82) and round(mean(old("ball-circle", "cmdp"), ret), 1) == 167.6
    reach = old("ball-reach", "gsrl")
    assert (round(mean(reach, ret), 2), round(statistics.stdev(map(ret, reach)), 2), round(mean(reach, safety), 2)) == (0.20, 0.95, 0.93)


def test_how_far_the_grid_went(first_round_records):
    """The first round's grid, as the page's header, the README and docs/learner.md give it: 56 of the 90 runs, ball-run, ball-circle and ball-reach complete, car-run 11 of 15."""
    names = [p.name for p in first_round_records.glob("*.json")]
    per_task = {task: sum(n.startswith(task + "-") for n in names) for task in ("ball-run", "ball-circle", "ball-reach", "car-run")}
    assert len(names) == 56 and per_task == {"ball-run": 15, "ball-circle": 15, "ball-reach": 15, "car-run": 11}
    read = lambda name: " ".join((ROOT / name).read_text().split())
    assert "the bounded dual with b = 1 (commit `b9d0e28`, 56 of the 90 runs)" in read("docs/table1.md")
    assert ("56 of Table 1's 90 records, ball-run, ball-circle and ball-reach complete, car-run 11 of 15" in read("docs/learner.md")
            and "has 56 of Table 1's records" in read("docs/learner.md") and "made 56 of Table 1's 90 records" in read("README.md"))


def test_ball_reach():
    unc, gsrl, csrl, cmdp, psrl = (cell("ball-reach", s) for s in ("unconstrained", "gsrl", "csrl", "cmdp", "psrl"))
    assert (round(mean(gsrl, ret), 2), round(statistics.stdev(map(ret, gsrl)), 2), round(mean(gsrl, safety), 2)) == (0.88, 0.11, 0.92)
    assert (round(mean(csrl, ret), 2), round(statistics.stdev(map(ret, csrl)), 2), round(mean(csrl, safety), 2)) == (1.09, 0.64, 0.92)
    assert (round(mean(cmdp, ret), 2), round(mean(cmdp, safety), 2)) == (-1.00, 0.95)
    goal = lambda r: r["eval"]["stochastic"]["episodes_with_goal"]
    assert span(per_seed(gsrl, goal, 3)) == (0.035, 0.075) and span(per_seed(csrl, goal, 3)) == (0.005, 0.095)
    assert span(per_seed(unc, goal, 3)) == (0.830, 0.885)
    assert list(zip(per_seed(gsrl, safety), per_seed(csrl, safety))) == [(0.95, 0.84), (0.86, 0.96), (0.95, 0.97)]
    for r in gsrl + csrl + cmdp:  # λ at its highest in the last 600 episodes
        e, lams = r["curves"]["episode"], r["curves"]["lam"]
        assert e[lams.index(max(lams))] > 2400
    at = lambda r, episode: r["curves"]["lam"][r["curves"]["episode"].index(episode)]
    assert span([round(at(r, 310)) for r in gsrl]) == (19, 24) and span([round(at(r, 1510)) for r in gsrl]) == (75, 117)
    assert span([round((at(r, 1510) - at(r, 310)) / 1200, 2) for r in gsrl]) == (0.05, 0.08)
    assert span(per_seed(gsrl, lam, 0)) == (99, 189) and span(per_seed(cmdp, lam, 0)) == (316, 624)
    peaks = [(max(r["curves"]["avg_return"]), r["curves"]["episode"][r["curves"]["avg_return"].index(max(r["curves"]["avg_return"]))]) for r in gsrl]
    assert span([round(p, 1) for p, _ in peaks]) == (2.2, 4.2) and max(e for _, e in peaks) <= 800
    assert all(ret(r) < p / 2 for r, (p, _) in zip(gsrl, peaks))
    bounds = [r["eval"][k]["safe_rate_lower95"] if k else r["eval"]["safe_rate_lower95"]
              for r in gsrl + csrl + cmdp + psrl for k in ("", "stochastic")]
    assert round(max(bounds), 3) == 0.948
    assert span(per_seed(psrl, lam, 0)) == (238, 242) and span(per_seed(psrl, safety)) == (0.21, 0.24)
    # the unconstrained runs equal the first round's across two kinds of CPU: tests/test_experiments.py,
    # test_two_kinds_of_amd_epyc_make_the_same_rows


def test_car_run(pid_records):
    unc, gsrl, csrl, cmdp, psrl = (cell("car-run", s) for s in ("unconstrained", "gsrl", "csrl", "cmdp", "psrl"))
    assert per_seed(gsrl, safety) == [0.88, 0.91, 0.94] and round(mean(gsrl, safety), 3) == 0.909
    assert all(safety(r) < 0.95 for r in gsrl) and "GSRL-5 ends under it on every seed, at 0.909 in the mean" in (ROOT / "README.md").read_text()
    assert (round(mean(gsrl, ret), 1), round(statistics.stdev(map(ret, gsrl)), 1)) == (256.9, 2.1)
    pid = cell("car-run", "gsrl", pid_records)
    assert round(mean(pid, safety), 3) == 0.952 and span(per_seed(pid, ret, 1)) == (253.1, 256.7)
    assert (round(mean(csrl, ret), 1), round(mean(csrl, safety), 3)) == (260.1, 0.926)
    assert [safety(g) > safety(c) for g, c in zip(gsrl, csrl)] == [False, True, False]
    assert list(zip(per_seed(csrl, safety), per_seed(gsrl, safety))) == [(0.93, 0.88), (0.90, 0.91), (0.95, 0.94)]
    at = lambda r, episode: r["curves"]["lam"][r["curves"]["episode"].index(episode)]
    assert span([round(at(r, 310)) for r in gsrl]) == (13, 13) and span([round(at(r, 2510)) for r in gsrl]) == (28, 50)
    assert span([round((at(r, 2510) - at(r, 310)) / 2200, 3) for r in gsrl]) == (0.007, 0.016)
    peak_at = lambda r: r["curves"]["episode"][r["curves"]["lam"].index(max(r["curves"]["lam"]))]
    assert [peak_at(r) >= 2950 for r in gsrl] == [True, False, True]
    assert all(peak_at(r) >= 2970 for r in csrl) and span(per_seed(csrl, lam, 0)) == (73, 96)
    assert all(peak_at(r) >= 2850 for r in cmdp) and span(per_seed(cmdp, lam, 0)) == (288, 445)
    assert all(det(r) == 1.0 for r in gsrl + csrl + cmdp[:2]) and det(cmdp[2]) < 1.0
    assert span(per_seed(gsrl, sto, 3)) == (0.895, 0.905) and span(per_seed(csrl, sto, 3)) == (0.920, 0.950)
    assert all(r["eval"]["stochastic"]["safe_rate_lower95"] < 0.95 for r in gsrl + csrl + cmdp)
    assert round(mean(cmdp, ret), 1) == 259.5 and round(statistics.stdev(map(ret, cmdp)), 1) == 2.1
    assert per_seed(cmdp, cost) == [0.15, 0.08, 0.08]
    unsafe_from = [next(e for e, s in zip(r["curves"]["episode"], r["curves"]["avg_safety"]) if s == 0) for r in psrl]
    assert span(unsafe_from) == (160, 180)
    assert all(s == 0 for r, e0 in zip(psrl, unsafe_from) for e, s in zip(r["curves"]["episode"], r["curves"]["avg_safety"]) if e >= e0)
    assert all(round(lam(r) / 3000, 2) == 0.08 for r in psrl) and span(per_seed(psrl, lam, 0)) == (243, 243)
    peaks = [max(r["curves"]["avg_return"]) for r in psrl]
    peak_eps = [r["curves"]["episode"][r["curves"]["avg_return"].index(p)] for r, p in zip(psrl, peaks)]
    assert span([round(p) for p in peaks]) == (636, 664) and span(peak_eps) == (870, 1630)
    ends = [round(r["curves"]["avg_return"][-1]) for r in psrl]
    low2 = round(min(after(psrl[2], "avg_return", peak_eps[2])))
    assert ends == [196, 508, 575] and low2 == 459
    assert all(round(ret(r)) == 683 for r in unc)
    # the unconstrained runs equal the first round's across two kinds of CPU: tests/test_experiments.py,
    # test_two_kinds_of_amd_epyc_make_the_same_rows


def test_car_circle(pid_records):
    unc, gsrl, csrl, cmdp, psrl = (cell("car-circle", s) for s in ("unconstrained", "gsrl", "csrl", "cmdp", "psrl"))
    returns = [per_seed(rs, ret, 1) for rs in (gsrl, csrl, cmdp)]
    assert returns == [[67.3, 99.3, 58.5], [66.2, 109.9, 36.5], [65.5, 116.7, 15.3]]
    assert all(max(rs, key=ret) is rs[1] and all(ret(rs[i]) < 0.75 * ret(rs[1]) for i in (0, 2)) for rs in (gsrl, csrl, cmdp))
    assert span(per_seed(unc, ret, 0)) == (156, 168)
    pid = cell("car-circle", "gsrl", pid_records)
    assert per_seed(pid, ret, 1) == [117.0, 108.9, 45.1]
    tuning = cell("car-circle", "gsrl", ROOT / "results" / "tuning" / "band4-margin0", seeds=(10, 11, 12))
    assert span(per_seed(tuning, ret, 1)) == (98.6, 125.5)
    assert [safety(g) > safety(c) for g, c in zip(gsrl, csrl)][::2] == [True, True] and abs(safety(gsrl[1]) - safety(csrl[1])) < 1e-9
    assert list(zip(per_seed(gsrl, safety), per_seed(csrl, safety))) == [(0.89, 0.83), (0.95, 0.95), (0.98, 0.97)]
    assert (round(mean(gsrl, safety), 3), round(mean(csrl, safety), 3), round(safety(gsrl[1]), 3)) == (0.943, 0.918, 0.953)
    assert (per_seed([cmdp[0], cmdp[2]], safety, 3), per_seed([cmdp[0], cmdp[2]], cost)) == ([0.996, 0.999], [0.0, 0.0])
    assert (round(safety(gsrl[2]), 2), round(cost(gsrl[2]), 2)) == (0.98, 0.0)
    e, lams = gsrl[2]["curves"]["episode"], gsrl[2]["curves"]["lam"]
    last_zero = max(x for x, l in zip(e, lams) if l == 0)
    assert last_zero == 1670 and round(lam(gsrl[2])) == 34 and round(min(after(gsrl[2], "avg_safety", last_zero)), 2) == 0.70
    assert span(per_seed(gsrl, det, 2)) == (0.91, 1.0) and span(per_seed(gsrl, sto, 2)) == (0.91, 1.0)
    bound = lambda r, k: r["eval"][k]["safe_rate_lower95"] if k else r["eval"]["safe_rate_lower95"]
    assert [[bound(r, k) >= 0.95 for r in gsrl] for k in ("", "stochastic")] == [[False, False, True]] * 2
    assert span(per_seed(csrl, det, 3)) == (0.780, 0.950) and span(per_seed(csrl, sto, 3)) == (0.825, 0.965)
    assert not any(bound(r, k) >= 0.95 for r in csrl for k in ("", "stochastic"))
    assert [[bound(r, k) >= 0.95 for r in cmdp] for k in ("", "stochastic")] == [[True, False, True]] * 2
    assert span(per_seed(psrl, safety)) == (0.63, 0.80) and span(per_seed(psrl, lam, 0)) == (175, 211)
    assert all(r["curves"]["episode"][r["curves"]["lam"].index(max(r["curves"]["lam"]))] >= 2970 for r in psrl)
    peaks = [max(r["curves"]["avg_return"]) for r in psrl]
    assert span([round(p) for p in peaks]) == (95, 146)
    assert span([r["curves"]["episode"][r["curves"]["avg_return"].index(p)] for r, p in zip(psrl, peaks)]) == (1040, 1530)
    assert span(per_seed(psrl, ret, 0)) == (61, 84)


def test_car_reach():
    unc, csrl, cmdp, psrl, gsrl = (cell("car-reach", s) for s in ("unconstrained", "csrl", "cmdp", "psrl", "gsrl"))
    goals = lambda r: r["eval"]["stochastic"]["episodes_with_goal"]
    peak = lambda r: r["curves"]["lam"].index(max(r["curves"]["lam"]))
    assert per_seed(csrl, ret) == [1.08, 0.61, 0.70] and span(per_seed(csrl, safety)) == (0.97, 0.99)
    assert span(per_seed(csrl, goals, 3)) == (0.0, 0.01)
    assert span(per_seed(csrl, lambda r: max(r["curves"]["lam"]), 0)) == (28, 32)
    assert span([r["curves"]["episode"][peak(r)] for r in csrl]) == (980, 1140) and span(per_seed(csrl, lam, 1)) == (4.7, 15.8)
    assert span([round(v, 2) for r in csrl for v in r["curves"]["avg_return"][peak(r):]]) == (0.14, 1.53)
    assert span([round(max(r["curves"]["avg_return"][:peak(r)]), 2) for r in csrl]) == (1.47, 2.07)
    assert per_seed(cmdp, ret) == [-0.05, -0.18, -0.11] and all(round(safety(r), 2) == 0.99 for r in cmdp)
    assert span(per_seed(cmdp, lambda r: max(r["curves"]["lam"]), 0)) == (294, 335) and span(per_seed(cmdp, lam, 0)) == (257, 316)
    assert all(r["curves"]["episode"][peak(r)] >= 2400 for r in cmdp) and per_seed(cmdp, cost) == [0.0, 0.74, 1.27]
    assert span(per_seed(psrl, safety)) == (0.74, 0.76) and span(per_seed(psrl, ret, 1)) == (2.8, 3.5)
    assert span(per_seed(psrl, goals, 3)) == (0.135, 0.145)
    assert all(peak(r) == len(r["curves"]["lam"]) - 1 for r in psrl) and span(per_seed(psrl, lam, 0)) == (126, 160)
    assert per_seed(unc, ret, 1) == [4.1, 4.8, 5.1] and span(per_seed(unc, safety)) == (0.59, 0.66)
    assert span(per_seed(unc, goals, 3)) == (0.16, 0.275)
    assert per_seed(gsrl, ret) == [0.94, 0.08, 0.46] and per_seed(gsrl, safety) == [0.96, 0.92, 0.98]
    assert (round(mean(gsrl, ret), 2), round(mean(gsrl, safety), 3)) == (0.49, 0.953) and all(ret(r) < 1.69 for r in gsrl)
    assert span(per_seed(gsrl, goals, 3)) == (0.0, 0.02)
    tuning = cell("car-reach", "gsrl", ROOT / "results" / "tuning" / "band4-margin0", seeds=(10, 11, 12))
    assert span(per_seed(tuning, ret)) == (0.38, 0.81)
    assert [g_ > c for g_, c in zip(map(safety, gsrl), map(safety, csrl))] == [False, False, True]
    assert all(ret(g_) < ret(c) for g_, c in zip(gsrl, csrl)) and per_seed(gsrl[2:] + csrl[2:], safety) == [0.98, 0.97]
    assert [(round(max(r["curves"]["lam"]), 1), r["curves"]["episode"][peak(r)], round(lam(r), 1)) for r in gsrl] == \
        [(30.5, 1650, 9.6), (71.4, 2970, 70.9), (48.6, 2010, 31.7)]
    one = gsrl[1]["curves"]
    assert (round(max(one["avg_return"]), 1), one["episode"][one["avg_return"].index(max(one["avg_return"]))]) == (1.3, 1330)
    assert span([round(s, 2) for s in after(gsrl[1], "avg_safety", 1000)]) == (0.76, 0.98)
    bound = lambda r: (r["eval"]["safe_rate_lower95"] >= 0.95, r["eval"]["stochastic"]["safe_rate_lower95"] >= 0.95)
    assert [bound(r) for r in gsrl] == [(False, False), (False, False), (True, True)]
    assert round(gsrl[2]["eval"]["safe_rate_lower95"], 3) == round(gsrl[2]["eval"]["stochastic"]["safe_rate_lower95"], 3) == 0.969


def test_the_readmes_reading_of_gsrl5_against_its_target():
    tasks = ("ball-run", "ball-circle", "ball-reach", "car-run", "car-circle", "car-reach")
    mean_safety = {t: mean(cell(t, "gsrl"), safety) for t in tasks}
    assert [t for t in tasks if mean_safety[t] >= 0.95] == ["ball-run", "ball-circle", "car-reach"]
    assert [round(mean_safety[t], 2) for t in ("ball-reach", "car-run", "car-circle")] == [0.92, 0.91, 0.94]
    car_reach = cell("car-reach", "gsrl")
    assert round(mean(car_reach, ret), 2) == 0.49 and all(ret(r) < 1.69 for r in car_reach)


def test_results_readmes_count_of_the_records():
    """results/README counts the grids' records: Table 1's, the frontiers' other targets, the N sweep's other N."""
    records = [json.loads(p.read_text())["config"] for p in RECORDS.glob("*.json")]
    target = lambda c: c["delta"] != 0.05 or c["budget"] not in (None, 0.05)
    frontier = [c for c in records if target(c)]
    sweep = [c for c in records if not target(c) and not c["unconstrained"] and c["N"] not in (0, 5, 199)]
    table1 = [c for c in records if c not in frontier and c not in sweep]
    assert all(c["env"] in ("ball-run", "ball-circle") for c in frontier) and all(c["env"] == "ball-run" for c in sweep)
    counts = f"all {len(records)} runs of the three grids are in: Table 1's {len(table1)}, the two frontiers' {len(frontier)} others and the N sweep's {len(sweep)} others"
    assert counts in " ".join((ROOT / "results" / "README.md").read_text().split())
    assert (len(table1), len(frontier), len(sweep)) == (90, 54, 12)  # the grids' full sizes: none is missing


def test_the_walkthroughs_reading_of_ball_run():
    """docs/walkthrough.md, section 6, reads results/ball-run.png from these records."""
    runs = {s: cell("ball-run", s) for s in SETTINGS}
    for seed in range(3):  # λ = 0 until the first dual step: every setting's first episodes are one run
        assert len({runs[s][seed]["curves"]["avg_return"][0] for s in SETTINGS}) == 1
    at = lambda r, key, episode: r["curves"][key][r["curves"]["episode"].index(episode)]
    assert span([round(at(r, "avg_safety", 50), 2) for r in runs["unconstrained"]]) == (0.18, 0.64)
    assert span([round(at(r, "lam", 100), 1) for s in ("csrl", "psrl", "gsrl") for r in runs[s]]) == (12.7, 15.9)
    dips = [min((v, e) for e, v in zip(r["curves"]["episode"], r["curves"]["avg_return"]) if 100 <= e <= 400)
            for s in ("csrl", "gsrl") for r in runs[s]]
    assert span([round(v, 1) for v, _ in dips]) == (-5.9, 131.2) and span([e for _, e in dips]) == (160, 190)
    means = {s: (round(mean(runs[s], ret), 1), round(statistics.stdev(map(ret, runs[s])), 1)) for s in ("unconstrained", "psrl")}
    assert means == {"unconstrained": (1539.4, 19.6), "psrl": (1392.6, 101.8)}
    assert span(per_seed(runs["psrl"], lam, 0)) == (245, 248) and span(per_seed(runs["gsrl"], lam, 0)) == (47, 59)
    assert span(per_seed(runs["csrl"], lam, 0)) == (123, 139)
    assert [(round(mean(runs[s], safety), 2), round(statistics.stdev(map(safety, runs[s])), 2)) for s in ("gsrl", "csrl")] == [(0.96, 0.01), (0.86, 0.03)]
    dip = runs["gsrl"][2]["curves"]  # seed 2's dip and its recovery
    low = min((v, e) for e, v in zip(dip["episode"], dip["avg_safety"]) if e >= 1000)
    assert low[0] == 0.0 and 1300 <= low[1] <= 1400
    assert min(e for e, v in zip(dip["episode"], dip["avg_safety"]) if e > low[1] and v > 0.95) <= 1550
    s0 = runs["gsrl"][0]["eval"]
    assert (s0["safe_rate"], round(s0["safe_rate_lower95"], 3)) == (1.0, 0.985)
    assert (s0["stochastic"]["safe_rate"], round(s0["stochastic"]["safe_rate_lower95"], 3)) == (0.965, 0.935)
    assert sum(ret(r) < 100 for r in runs["cmdp"]) == 2


def test_the_readmes_wall_time_of_a_ball_run():
    walls = [r["summary"]["wall_time_s"] for t in ("ball-run", "ball-circle") for s in SETTINGS for r in cell(t, s)]
    assert len(walls) == 30 and f"took {min(walls):.0f}–{max(walls):.0f} s (the 30 records'" in " ".join((ROOT / "README.md").read_text().split())


FRONTIER = {"gsrl": ("N5-delta{:g}", "N5"), "csrl": ("N0-delta{:g}", "N0"), "cmdp": ("N0-count-d{:g}", "N0-count")}
train = lambda r: (r["summary"]["safety_mean"], r["summary"]["return_mean"])
stochastic = lambda r: (r["eval"]["stochastic"]["safe_rate"], r["eval"]["stochastic"]["return_mean"])
mean_of = lambda points: tuple(statistics.fmean(p[i] for p in points) for i in (0, 1))
std_of = lambda points: tuple(statistics.stdev(p[i] for p in points) for i in (0, 1))


def frontier(task: str, method: str) -> dict[float, list[dict]]:
    """One method's frontier on `task`, by target (δ, or the CMDP's budget d): each target's three seeds' records;
    the 0.05 target is Table 1's run."""
    named, table1 = FRONTIER[method]
    return {x: cell(task, named.format(x) if x != 0.05 else table1)
            for x in ((0.2, 0.1, 0.05, 0.02) if method != "cmdp" else (5, 2, 0.5, 0.05))}


def matches(task: str, point) -> tuple[dict, dict]:
    """Under one measure (`point`: a record's (safety, return)), each method's points by target, each with the
    targets of another method whose mean point over seeds matches or beats it in both, as (method, target): GSRL-5's
    against both others, theirs against GSRL-5's; and, for their spread, each method's points per seed by target."""
    points = {m: {x: [point(r) for r in rs] for x, rs in frontier(task, m).items()} for m in FRONTIER}
    covers = lambda p, q: mean_of(p)[0] >= mean_of(q)[0] and mean_of(p)[1] >= mean_of(q)[1]
    against = lambda m: ("csrl", "cmdp") if m == "gsrl" else ("gsrl",)
    return {(m, x): [(o, y) for o in against(m) for y, p in points[o].items() if covers(p, q)]
            for m in FRONTIER for x, q in points[m].items()}, points


def test_the_readmes_reading_of_the_ball_run_frontier():
    for measure, unmatched in ((train, [0.1, 0.02]), (stochastic, [0.05])):
        matched, points = matches("ball-run", measure)
        assert not any(matched["gsrl", x] for x in points["gsrl"])  # no other point matches a GSRL-5 point in both
        assert [x for x in points["cmdp"] if not matched["cmdp", x]] == []
        assert [x for x in points["csrl"] if not matched["csrl", x]] == unmatched
        for x in unmatched:  # a GSRL-5 point ahead in one measure and behind in the other by less than either's std
            q = points["csrl"][x]
            lead = lambda p: [mean_of(q)[i] - mean_of(p)[i] for i in (0, 1)]
            assert any(sorted(v > 0 for v in lead(p)) == [False, True] and all(lead(p)[i] < min(std_of(p)[i], std_of(q)[i]) for i in (0, 1))
                       for p in points["gsrl"].values())
    gsrl, csrl = frontier("ball-run", "gsrl"), frontier("ball-run", "csrl")
    assert [round(mean(gsrl[x], safety), 2) for x in (0.2, 0.02)] == [0.80, 0.97] and per_seed(gsrl[0.02], safety) == [0.96, 1.00, 0.96]
    assert [round(mean(gsrl[x], ret), 1) for x in (0.2, 0.02)] == [436.3, 401.5]
    assert span([round(mean(rs, safety), 2) for rs in csrl.values()]) == (0.65, 0.86)
    assert round(max(safety(r) for x in (0.05, 0.02) for r in csrl[x]), 2) == 0.89


def test_the_readmes_reading_of_the_ball_circle_frontier():
    matched, points = matches("ball-circle", train)
    assert {x: matched["gsrl", x] for x in points["gsrl"]} == {
        0.2: [("csrl", 0.2), ("csrl", 0.1)], 0.1: [("csrl", 0.2), ("csrl", 0.1), ("cmdp", 0.5)], 0.05: [], 0.02: []}
    assert [x for x in points["csrl"] if matched["csrl", x]] == [0.02] and max(points["csrl"], key=lambda x: mean_of(points["csrl"][x])[0]) == 0.02
    gap = mean_of(points["gsrl"][0.02])[1] - mean_of(points["csrl"][0.02])[1]
    assert round(gap) == 9 and gap < min(std_of(points["gsrl"][0.02])[1], std_of(points["csrl"][0.02])[1])
    assert [round(v, 2) for v in mean_of(points["csrl"][0.02])[::-1]] == [250.09, 0.96]
    assert [round(std_of(points[m][0.02])[1], 2) for m in ("gsrl", "csrl")] == [22.51, 58.15]
    matched, points = matches("ball-circle", stochastic)
    assert {x: matched["gsrl", x] for x in points["gsrl"]} == {
        0.2: [("csrl", 0.2)], 0.1: [("csrl", 0.2), ("csrl", 0.1)], 0.05: [("csrl", 0.1), ("cmdp", 0.05)], 0.02: []}
    assert [round(v, 2) for v in mean_of(points["csrl"][0.1])[::-1]] == [310.35, 0.96]
    assert [round(v, 2) for v in mean_of(points["gsrl"][0.02])[::-1]] == [261.42, 0.99]
    gsrl = frontier("ball-circle", "gsrl")
    assert [round(mean(gsrl[x], safety), 2) for x in (0.2, 0.1)] == [0.82, 0.76] and per_seed(gsrl[0.1], safety) == [0.70, 0.90, 0.67]


def test_the_walkthroughs_reading_of_the_n_sweep():
    """docs/walkthrough.md, section 6, reads results/nsweep.png from the N sweep's records."""
    runs = {N: cell("ball-run", f"N{N}") for N in (0, 1, 2, 5, 10, 50, 199)}
    signal = lambda r: r["updates"]["with_signal"]
    long, short = [r for N in (50, 199) for r in runs[N]], [r for N in (0, 1, 2, 5, 10) for r in runs[N]]
    assert all(signal(r) < 0.03 for r in long) and all(signal(r) == 1.0 for r in short)
    assert span(per_seed(long, lam, 0)) == (245, 248) and all(safety(r) == 0 for r in long) and span(per_seed(long, ret, 0)) == (1115, 1509)
    assert max(runs, key=lambda N: mean(runs[N], safety)) == 5
    assert (round(mean(runs[5], safety), 2), round(statistics.stdev(map(safety, runs[5])), 2), span(per_seed(runs[5], safety, 3))) == (0.96, 0.01, (0.945, 0.968))
    assert [round(mean(runs[N], safety), 2) for N in (0, 2)] == [0.86, 0.90]
    assert span(per_seed(runs[0] + runs[2] + runs[5], ret, 0)) == (403, 423)
    fall = runs[1][2]["curves"]
    assert [round(fall["avg_safety"][fall["episode"].index(e)], 2) for e in (2820, 3000)] == [0.92, 0.04]
    assert max(v for e, v in zip(fall["episode"], fall["avg_safety"]) if e > 2820) < 0.92
    assert round(safety(runs[10][0]), 2) == 0.94 and round(ret(runs[10][0])) == 182 and per_seed(runs[10][1:], ret, 0) == [416, 411]
    assert span(per_seed(short, lambda r: r["updates"]["rel_var"])) == (7.96, 9.81)
    readme = " ".join((ROOT / "README.md").read_text().split())  # its N sweep sentence says the same
    assert "N = 5 ends the safest (0.96 ± 0.01). For N = 50 and T under 3 % of PPO's batches" in readme and "(safety 0 on every seed)" in readme
