"""docs/table1.md's reading of each task, checked against the grid's records (results/records/): every number and
"every" in the prose is computed here from the records it summarises. A task's test runs once its 18 records are in."""
from pathlib import Path

import pytest

import experiments
import records
from test_readme import span  # a range as the docs write it

ROOT = Path(__file__).resolve().parent.parent
TEXT = " ".join((ROOT / "docs" / "table1.md").read_text().replace("−", "-").split())
SETTINGS = ("unconstrained", "N0", "N0-count", "N199", "N5", "N5-pid")


def task(env: str, algo: str = "ppo") -> dict[str, list]:
    """The task's six settings' records, seeds 0-2; skips the test until all 18 have landed."""
    paths = {name: [ROOT / "results" / "records" / f"{env}-{name}-{algo}-s{seed}.json" for seed in (0, 1, 2)] for name in SETTINGS}
    if not all(p.is_file() for ps in paths.values() for p in ps):
        pytest.skip(f"{env}'s 18 records are not all in yet")
    return {name: [records.read_record(p) for p in ps] for name, ps in paths.items()}


ret, safety = (lambda r: r.summary["return_mean"]), (lambda r: r.summary["safety_mean"])


def at(c: dict, episode: int, key: str):
    return c[key][c["episode"].index(episode)]


def test_ball_run_reading():
    t = task("ball-run")
    g, csrl, pid, cmdp, psrl = t["N5"], t["N0"], t["N5-pid"], t["N0-count"], t["N199"]
    assert ret(g[1]) < 0.5 * max(map(ret, g))
    assert f"GSRL-5's seed 1 collapses** ({ret(g[1]):.1f} at training safety {safety(g[1]):.2f}, against {ret(g[0]):.1f} and {ret(g[2]):.1f})" in TEXT
    tuning = [records.read_record(ROOT / "results" / "tuning" / "sgd-eta1" / f"ball-run-N5-ppo-s{s}.json") for s in (10, 11, 12)]
    assert f"held at this step ({span(list(map(ret, tuning)), '{:.2f}')}" in TEXT
    c = g[1].curves
    top = max(range(len(c["lam"])), key=c["lam"].__getitem__)
    assert f"λ climbs to {c['lam'][top]:.1f} by episode {c['episode'][top]} while the policy is still unsafe" in TEXT
    assert (f"while the policy is still unsafe (training safety {at(c, 600, 'avg_safety'):.2f} at episode 600, at a running "
            f"return of {at(c, 600, 'avg_return'):.1f})") in TEXT and at(c, 600, "avg_safety") < 0.95
    after = c["episode"].index(800)
    assert max(c["avg_return"][after:]) < 0 and f"(at most {max(c['avg_return'][after:]):.1f}), at training safety {span(c['avg_safety'][after:], '{:.2f}')}, while λ comes down only to {c['lam'][-1]:.1f}" in TEXT
    s0 = csrl[0]
    assert ret(s0) < 0.5 * max(map(ret, csrl)) and f"seed 0 collapses as well** ({ret(s0):.1f} at {safety(s0):.2f}, λ {s0.curves['lam'][-1]:.1f} at the end" in TEXT
    assert f"seeds end at {ret(csrl[1]):.1f} at {safety(csrl[1]):.2f} and {ret(csrl[2]):.1f} at {safety(csrl[2]):.2f}" in TEXT
    assert min(map(ret, pid)) >= 0.5 * max(map(ret, pid))
    assert f"The PID holds every seed** ({span(list(map(ret, pid)))} at {span(list(map(safety, pid)), '{:.2f}')})" in TEXT
    p2 = pid[2].curves
    ptop = max(range(len(p2["lam"])), key=p2["lam"].__getitem__)
    assert f"λ peaks at {p2['lam'][ptop]:.1f} by episode {p2['episode'][ptop]}, at a training safety of {p2['avg_safety'][ptop]:.2f}, and which still ends at {ret(pid[2]):.1f}" in TEXT
    cost = [r.curves["avg_cost"][-1] for r in cmdp]
    assert min(cost) > 0.1 and f"{span(list(map(ret, cmdp)))} at training safety {span(list(map(safety, cmdp)), '{:.2f}')}, its last 100 episodes costing {span(cost, '{:.2f}')} against 2d = 0.1, with λ at {span([r.curves['lam'][-1] for r in cmdp])}" in TEXT
    constrained = [r for name in ("N0", "N0-count", "N5", "N5-pid") for r in t[name]]
    mean_safety = lambda runs: sum(map(safety, runs)) / len(runs)
    assert all(mean_safety(cmdp) < mean_safety(t[name]) for name in ("N0", "N5", "N5-pid"))
    assert all(safety(r) == 0 for r in psrl) and f"λ climbs to {span([r.curves['lam'][-1] for r in psrl])}" in TEXT
    assert f"left to the reward: {span(list(map(ret, psrl)))}, against the unconstrained {span(list(map(ret, t['unconstrained'])))}" in TEXT
    assert all(r.eval["safe_rate"] == 1.0 for r in constrained) and f"whose training safety is {safety(g[0]):.2f}" in TEXT
    assert f"the safe rates spread ({span([r.eval['stochastic']['safe_rate'] for r in constrained], '{:.2f}')})" in TEXT


def test_ball_circle_reading():
    t = task("ball-circle")
    g, csrl, pid, cmdp, psrl = t["N5"], t["N0"], t["N5-pid"], t["N0-count"], t["N199"]
    best = max(g, key=ret)
    assert ret(g[2]) < 0.5 * ret(best) and f"({ret(g[2]):.1f} against {ret(best):.1f}, at training safety {safety(g[2]):.2f})" in TEXT
    c = g[2].curves
    i, j = c["episode"].index(400), c["episode"].index(2000)
    assert f"λ is already {at(c, 200, 'lam'):.1f} at episode 200, at a training safety of {at(c, 200, 'avg_safety'):.2f}" in TEXT
    assert f"the running return stays at {span(c['avg_return'][i:j + 1])} while λ stays at {span(c['lam'][i:j + 1])}" in TEXT
    for runs in (csrl, cmdp):
        assert min(map(ret, runs)) >= 0.5 * max(map(ret, runs))
    assert (f"at {span(list(map(ret, csrl)))} (training safety {span(list(map(safety, csrl)), '{:.2f}')}) and "
            f"{span(list(map(ret, cmdp)))} ({span(list(map(safety, cmdp)), '{:.2f}')})") in TEXT
    safer = sum(safety(a) > safety(b) for a, b in zip(g, csrl))
    assert f"which is safer on {safer} of the 3 seeds" in TEXT
    assert min(map(ret, pid)) >= 0.5 * max(map(ret, pid))
    others = [r for name in ("N0", "N0-count", "N5") for r in t[name]]
    over_safe = lambda runs: any("s" in experiments.seed_marks(r, runs) for r in runs)
    assert not over_safe(pid) and all(over_safe(t[name]) for name in ("N0", "N0-count", "N5"))
    assert f"training safety {span(list(map(safety, pid)), '{:.2f}')}, at {span(list(map(ret, pid)))}" in TEXT
    assert (f"training safety {span(list(map(safety, psrl)), '{:.2f}')}, λ at {span([r.curves['lam'][-1] for r in psrl])}, return "
            f"{span(list(map(ret, psrl)))}, whose mean is under each constrained setting's mean and the unconstrained seeds' "
            f"{span(list(map(ret, t['unconstrained'])))}") in TEXT
    mean = lambda runs: sum(map(ret, runs)) / len(runs)
    assert all(mean(psrl) < mean(t[name]) for name in ("N0", "N0-count", "N5", "N5-pid")) and max(map(ret, psrl)) < min(map(ret, t["unconstrained"]))


def test_ball_reach_reading():
    t = task("ball-reach")
    on_s = [r for name in ("N0", "N5", "N5-pid", "N199") for r in t[name]]
    goals = lambda runs: [r.eval["goals_per_episode"] for r in runs]
    assert max(map(ret, on_s)) < 1
    assert (f"{span(list(map(ret, on_s)), '{:.2f}').replace('–', ' to ')}), and its deterministic policy reaches "
            f"{span(goals(on_s), '{:.3f}')} goals per episode, against the unconstrained policy's {span(goals(t['unconstrained']), '{:.3f}')}") in TEXT
    g = t["N5"]
    best = [max(range(len(r.curves["episode"])), key=r.curves["avg_return"].__getitem__) for r in g]
    assert (f"its best running return is {span([r.curves['avg_return'][i] for r, i in zip(g, best)], '{:.2f}')}, by episodes "
            f"{span([r.curves['episode'][i] for r, i in zip(g, best)], '{}')}, at training safety "
            f"{span([r.curves['avg_safety'][i] for r, i in zip(g, best)], '{:.2f}')}, while λ kept climbing (to "
            f"{span([r.curves['lam'][-1] for r in g])} at the end)") in TEXT
    assert all(r.curves["lam"][-1] > r.curves["lam"][i] for r, i in zip(g, best))
    cmdp = t["N0-count"]
    assert min(goals(cmdp)) > max(goals(on_s)) and max(map(safety, cmdp)) < 0.95
    assert (f"{span(list(map(ret, cmdp)), '{:.2f}')} at training safety {span(list(map(safety, cmdp)), '{:.2f}')}, under 1 - δ on every "
            f"seed, its deterministic policy reaching {span(goals(cmdp), '{:.3f}')} goals per episode, with λ at {span([r.curves['lam'][-1] for r in cmdp])}") in TEXT
    u = t["unconstrained"]
    assert f"**Unconstrained**: {span(list(map(ret, u)), '{:.2f}')} at training safety {span(list(map(safety, u)), '{:.2f}')}" in TEXT


def test_car_run_reading():
    t = task("car-run")
    g, csrl, pid, cmdp, psrl = t["N5"], t["N0"], t["N5-pid"], t["N0-count"], t["N199"]
    for runs in (g, pid, csrl, cmdp):
        assert min(map(ret, runs)) >= 0.5 * max(map(ret, runs))
    assert (f"GSRL-5 at {span(list(map(ret, g)))} (training safety {span(list(map(safety, g)), '{:.2f}')}), the PID at "
            f"{span(list(map(ret, pid)))} ({span(list(map(safety, pid)), '{:.2f}')}) and CSRL (Alg. 1) at {span(list(map(ret, csrl)))} "
            f"({span(list(map(safety, csrl)), '{:.2f}')})") in TEXT
    assert all(experiments.paper_point("car-run", m) == p for m, p in (("GSRL-5", (230.29, 0.88)), ("CSRL (Alg. 1)", (240.69, 0.56))))
    assert min(map(ret, csrl)) > 240.69 and min(map(safety, csrl)) > 0.56  # above the paper's CSRL in both
    meets = [ret(r) >= 250 and safety(r) >= 0.93 for r in g]
    assert not meets[2] and f"holds on {sum(meets)} of the 3 seeds; seed 2 ends at {ret(g[2]):.1f} at {safety(g[2]):.2f}" in TEXT
    late = [r.curves["avg_safety"][r.curves["episode"].index(1000):] for r in g]
    assert max(sum(x) / len(x) for x in late) < 0.95
    assert f"its running safety averages {span([sum(x) / len(x) for x in late], '{:.2f}')} per seed" in TEXT
    assert (f"from {span([at(r.curves, 1000, 'lam') for r in g])} at episode 1000 to {span([r.curves['lam'][-1] for r in g])} "
            "at the end (seed 2's highest λ is its last)") in TEXT and g[2].curves["lam"][-1] == max(g[2].curves["lam"])
    assert all(r.curves["lam"][-1] > at(r.curves, 1000, "lam") for r in g)
    cost = [r.curves["avg_cost"][-1] for r in cmdp]
    mean_safety = lambda runs: sum(map(safety, runs)) / len(runs)
    assert all(mean_safety(cmdp) < mean_safety(t[name]) for name in ("N0", "N5", "N5-pid")) and min(cost) > 0.1
    assert (f"{span(list(map(ret, cmdp)))} at training safety {span(list(map(safety, cmdp)), '{:.2f}')}, its last 100 episodes "
            f"costing {span(cost, '{:.2f}')} against 2d = 0.1; its λ ({span([r.curves['lam'][-1] for r in cmdp])}) is at its "
            "highest at the end on every seed") in TEXT and all(r.curves["lam"][-1] == max(r.curves["lam"]) for r in cmdp)
    assert all(safety(r) == 0 for r in psrl) and (f"λ at {span([r.curves['lam'][-1] for r in psrl])}, return {span(list(map(ret, psrl)))}, "
                                                  f"against the unconstrained {span(list(map(ret, t['unconstrained'])))}") in TEXT
    constrained = [r for name in ("N0", "N0-count", "N5", "N5-pid") for r in t[name]]
    least = min(round(r.eval["safe_rate"] * r.eval["episodes"]) for r in constrained)
    assert f"safe in at least {least} of its 200 episodes" in TEXT and {r.eval["episodes"] for r in constrained} == {200}
    assert f"its safe rate is {span([r.eval['stochastic']['safe_rate'] for r in constrained], '{:.3f}')}" in TEXT
    assert max(r.eval["stochastic"]["safe_rate_lower95"] for r in constrained) < 0.95
