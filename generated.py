"""The generated blocks of the README and docs/: Table 1's (`readme_table1`), a frontier's (`readme_frontier`) and
the study's targets (`targets_table`), each remade from the records its marker names (`generated_blocks`), so that
no number or count in the prose's tables can drift from the records. `make docs` writes them; tests/test_readme.py
fails when a file differs from its remade self."""
from __future__ import annotations

import re
import statistics
from pathlib import Path

import envs
import experiments
from config import Config
from records import Run, mean_std, read_record, seed_list, seeds_table, setting_name

LEGEND = ("Each cell is return at training safety: the paper's statistic (the mean of the last 100 running averages, "
          "each over 100 episodes), as the mean ± sample std (n − 1) over the seeds of the return, at the mean of the "
          "safety. Marks name seeds: over-safe, a constrained run whose training safety ends at 0.99 or more; low, a "
          "return under half the cell's best seed's; \"seeds … only\", the seeds whose records have landed. The "
          "paper's row is its Table 1, one run per cell, without a spread.")


def readme_table1(runs: list[Run], N: int = 5) -> str:
    """The README's Table 1 block, generated from the records so that no number or count in it can drift from them:
    per task and setting the mean ± sample std over seeds of the paper's statistic, return at training safety, with
    the seeds' marks (`seed_marks`) in words, the paper's pair below; then the paper's claims counted over the
    task-seeds by each measure (`experiments.claims_table`), and what the records say of each (`verdict`). While a grid runs it shows what has landed: a cell names how many seeds it has (or that it
    has none yet), and the claims are counted over the task-seeds whose runs all have records."""
    runs = [r for r in runs if r.cfg.delta == Config.delta and r.cfg.budget in (None, r.cfg.delta)]  # not a frontier's
    names = list(experiments.settings(N, runs[0].cfg.horizon))
    runs = [r for r in runs if setting_name(r.cfg) in names]  # nor the N sweep's
    envs_in = [e for e in envs.ENV_NAMES if any(r.cfg.env == e for r in runs)]
    seeds = sorted({r.cfg.seed for r in runs})
    run_of = {(r.cfg.env, setting_name(r.cfg), r.cfg.seed): r for r in runs}
    cell = {(e, n): [run_of[e, n, s] for s in seeds if (e, n, s) in run_of] for e in envs_in for n in names}

    def shown(members):
        if not members:
            return "no record yet"
        marks = {m: [r.cfg.seed for r in members if m in experiments.seed_marks(r, members)] for m in "cs"}
        words = [f"{what}: {seed_list(marks[m])}" for m, what in (("s", "over-safe"), ("c", "low")) if marks[m]]
        words += [f"{seed_list([r.cfg.seed for r in members])} only"] * (len(members) < len(seeds))
        return (f"{mean_std([r.summary['return_mean'] for r in members])} at "
                f"{statistics.fmean(r.summary['safety_mean'] for r in members):.2f}" + (f" ({'; '.join(words)})" if words else ""))
    lines = [LEGEND, "", f"| task | {' | '.join(names)} |", "|---|" + "---|" * len(names)]
    for e in envs_in:
        task = e + " (TD3)" * any(r.cfg.algo == "td3" for r in runs if r.cfg.env == e)
        lines += [f"| {task} | " + " | ".join(shown(cell[e, n]) for n in names) + " |",
                  "| paper | " + " | ".join(experiments.PAPER[e]) + " |" * (len(names) - len(experiments.PAPER[e]) + 1)]

    complete = [(e, s) for e in envs_in for s in seeds if all((e, n, s) in run_of for n in names)]
    gsrl, total = f"GSRL-{N}", len(envs.ENV_NAMES) * len(seeds)
    if not complete:
        return "\n".join(lines + ["", f"**The paper's claims** are counted over the task-seeds whose {len(names)} runs all "
                                   "have records; none has yet."]) + "\n" + made_by(runs)
    held = experiments.claims(run_of, complete, names, gsrl)
    lines += ["", f"**The paper's claims over the {len(complete)} task-seeds**"
              + (f" whose {len(names)} runs have records so far (of {total} in the full grid)" if len(complete) < total else "")
              + f", on the paper's five settings (per task: docs/table1.md):", "", experiments.claims_table(held), "",
              VERDICT_RULE]
    lines += [f"- {claim}: {verdict(by)}." for claim, by in held.items()]
    return "\n".join(lines) + "\n" + made_by(runs)


VERDICT_RULE = ("A claim is supported when it holds on at least two thirds of the task-seeds by the training statistic "
                "and by both evaluations, contradicted when it holds on at most one third by all three, and weakened "
                "otherwise (an equal pair does not count as holding).")


def verdict(by: dict) -> str:
    """What the records say of one claim (`VERDICT_RULE`), with its counts by each measure."""
    held = {m: sum(v == 1 for v in on.values()) for m, on in by.items()}
    n = len(next(iter(by.values())))
    word = ("support" if all(3 * k >= 2 * n for k in held.values()) else
            "contradict" if all(3 * k <= n for k in held.values()) else "weaken")
    return f"the records {word} it ({'; '.join(f'{m} {k} of {n}' for m, k in held.items())})"


def claims_by_task(runs: list[Run], N: int = 5) -> str:
    """docs/table1.md's count of the paper's claims per task: for each claim and task, on how many of the task's seeds
    it holds by the training statistic / the deterministic evaluation / the stochastic one."""
    names = list(experiments.settings(N, runs[0].cfg.horizon))
    run_of = {(r.cfg.env, setting_name(r.cfg), r.cfg.seed): r for r in runs if r.cfg.delta == Config.delta
              and r.cfg.budget in (None, r.cfg.delta)}
    seeds = sorted({s for *_, s in run_of})
    complete = [(e, s) for e in envs.ENV_NAMES for s in seeds if all((e, n, s) in run_of for n in names)]
    if not complete:
        return "No task-seed has all its records yet.\n"
    held = experiments.claims(run_of, complete, names, f"GSRL-{N}")
    tasks = list(dict.fromkeys(e for e, _ in complete))
    per = lambda on, e: sum(v == 1 for (te, _), v in on.items() if te == e)
    lines = ["| claim (training / eval det / eval sto) | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    lines += [f"| {claim} | " + " | ".join(" / ".join(str(per(on, e)) for on in by.values())
                                          + f" of {sum(te == e for te, _ in complete)}" for e in tasks) + " |"
              for claim, by in held.items()]
    return "\n".join(lines) + "\n"


def made_by(runs: list[Run]) -> str:
    """Which commits made the records, and on which machines (CPU model and torch's CPU capability) they trained."""
    commits = sorted({r.commit for r in runs})
    machines = sorted({f"{m['cpu']} ({m['torch_cpu_capability']})" for r in runs for m in r.summary.get("machines", [])})
    return (f"\nThe {len(runs)} records were made by commit{'s' * (len(commits) > 1)} {', '.join(f'`{c}`' for c in commits)}"
            + (f", trained on {' and '.join(machines)}" if machines else "") + ".\n")


def compute_table(runs: list[Run]) -> str:
    """The grid's compute from its records' `summary.wall_time_s` (training only, from episode 1 to the last; a resumed
    run goes on from its checkpoint's time, so episodes trained again after a crash count once; the evaluations are
    not counted): per task and learner, how many runs, the least and the longest run, and their sum; then all runs."""
    by = {}
    for r in runs:
        by.setdefault((r.cfg.env, r.cfg.algo), []).append(r.summary["wall_time_s"])
    hours = lambda ts: f"{sum(ts) / 3600:.1f} h"
    lines = ["| task, learner | runs | one run's training | all runs' training |", "|---|---|---|---|"]
    lines += [f"| {env}, {algo.upper()} | {len(ts)} | {min(ts):.0f}–{max(ts):.0f} s | {hours(ts)} |" for (env, algo), ts in by.items()]
    every = [t for ts in by.values() for t in ts]
    lines.append(f"| all | {len(every)} | {min(every):.0f}–{max(every):.0f} s | {hours(every)} |")
    return "\n".join(lines) + "\n"


def curve_verdict(ours: list[tuple[float, float]], theirs: list[tuple[float, float]]) -> str:
    """Where one frontier lies against another, each a list of (safety, return) points: "lies above" when each of
    their points is matched or beaten in both by one of ours, "lies below" when each of ours is by one of theirs,
    "lies level with" when both hold, "crosses" when neither does (each curve is better somewhere)."""
    covers = lambda a, b: all(any(p[0] >= q[0] and p[1] >= q[1] for p in a) for q in b)
    return {(True, True): "lies level with", (True, False): "lies above", (False, True): "lies below",
            (False, False): "crosses"}[covers(ours, theirs), covers(theirs, ours)]


def paper_on_curve(env: str, curve: list[tuple[float, float, float, float]], gsrl: str) -> str:
    """Where the paper's GSRL point of `env` lies against this GSRL curve, by the training statistic. `curve` holds,
    per δ, (mean safety, mean return, the return's sample std over seeds, δ). The curve is read at the paper's safety,
    linearly between the two points whose safeties bracket it; the paper's return lies on the curve when it is within
    the larger of those two points' stds of the curve's return there, under or above it otherwise. Outside the
    curve's range of safety, the point is compared with the curve's nearest end: under the curve when that end is
    safer and higher in return by more than its std, above it when that end is less safe and lower by more than it."""
    ret, safety = experiments.paper_point(env, gsrl)
    points = sorted(curve)
    pair = next(((a, b) for a, b in zip(points, points[1:]) if a[0] <= safety <= b[0]), None)
    said = f"The paper's {gsrl} point, {ret:.2f} at {safety:.2f},"
    if pair is None:
        s, r, sd, d = points[0] if safety < points[0][0] else points[-1]
        outside = f"{said} lies outside this {gsrl} curve's range of training safety ({points[0][0]:.2f}–{points[-1][0]:.2f})"
        if abs(r - ret) <= sd or (r > ret) != (s > safety):
            return f"{outside}: the curve cannot be read at the paper's safety."
        return (f"{outside} and {'under' if r > ret else 'above'} it: its nearest end, δ = {d:g}, is "
                f"{'safer' if s > safety else 'less safe'} at {s:.2f} and makes {r:.2f}, {'more' if r > ret else 'less'} "
                f"than the paper by more than its return std over seeds ({sd:.2f}).")
    (s0, r0, sd0, d0), (s1, r1, sd1, d1) = pair
    here = r0 if s1 == s0 else r0 + (r1 - r0) * (safety - s0) / (s1 - s0)
    where = "on" if abs(ret - here) <= max(sd0, sd1) else "under" if ret < here else "above"
    return (f"{said} lies {where} this {gsrl} curve: at the paper's safety of {safety:.2f}, this {gsrl} makes "
            f"{here:.2f} (read between δ = {d0:g} and δ = {d1:g}, whose return stds over seeds are {sd0:.2f} and {sd1:.2f}).")


def cli_default(command, name: str) -> str:
    """The default of option `name` of one of experiments.py's commands: the grid its blocks read."""
    return next(p.default for p in command.params if p.name == name)


def frontier_runs(runs: list[Run], env: str, N: int = 5) -> tuple[dict, list[float], list[float], list[int]]:
    """The runs of `env`'s frontier among `runs`, by (method, δ or budget), for the targets and seeds that
    `experiments.py frontier` runs by default; with those targets (δ, then the budgets, loosest first) and seeds."""
    gsrl, csrl, cmdp = f"GSRL-{N}", "CSRL (Alg. 1)", "CSRL (eq. 4)"
    runs = [r for r in runs if r.cfg.env == env]
    by = {}
    for r in runs:
        method = setting_name(r.cfg)
        if method in (gsrl, csrl) and r.cfg.dual_on == "episode":
            by.setdefault((method, r.cfg.delta), []).append(r)
        elif method == cmdp:
            by.setdefault((cmdp, r.cfg.budget), []).append(r)
    seeds = [int(x) for x in cli_default(experiments.frontier_cmd, "seeds").split(",")]
    deltas = sorted(experiments.DELTAS, reverse=True)  # the targets and seeds `experiments.py frontier` runs
    budgets = sorted(experiments.BUDGETS.get(env, experiments.DEFAULT_BUDGETS), reverse=True)
    by = {k: [r for r in members if r.cfg.seed in seeds] for k, members in by.items() if k[1] in (deltas if k[0] != cmdp else budgets)}
    return by, deltas, budgets, seeds


def frontier_have(by: dict, deltas: list[float], seeds: list[int]) -> tuple[int, int]:
    """How many of a frontier's runs have records, and how many it has: three methods × targets × seeds."""
    return sum(map(len, by.values())), 3 * len(deltas) * len(seeds)


def gsrl_on_paper(by: dict, deltas: list[float], env: str, N: int = 5) -> str:
    """`paper_on_curve` for a complete frontier: the GSRL curve's mean safety, mean return and return std per δ."""
    members = lambda x: by[f"GSRL-{N}", x]
    return paper_on_curve(env, [(statistics.fmean(r.summary["safety_mean"] for r in members(x)),
                                 statistics.fmean(r.summary["return_mean"] for r in members(x)),
                                 statistics.stdev([r.summary["return_mean"] for r in members(x)]) if len(members(x)) > 1 else 0.0, x)
                                for x in deltas], f"GSRL-{N}")


def readme_frontier(runs: list[Run], env: str, N: int = 5) -> str:
    """A frontier's block for one task, generated from the records: by target, each method's paper's statistic
    (return at training safety, mean ± sample std over seeds), then which method is safest in the mean at each
    target, the CMDP's costs, where GSRL's curve lies against each other method's (`curve_verdict`), where the
    paper's GSRL point lies against it (`paper_on_curve`), and how many policies each evaluation finds safe in every
    episode."""
    gsrl, csrl, cmdp = f"GSRL-{N}", "CSRL (Alg. 1)", "CSRL (eq. 4)"
    by, deltas, budgets, seeds = frontier_runs(runs, env, N)

    def cell(members):
        if not members:
            return "no record yet"
        have = sorted(r.cfg.seed for r in members)
        return (f"{mean_std([r.summary['return_mean'] for r in members])} at {mean_std([r.summary['safety_mean'] for r in members])}"
                + (f" ({seed_list(have)} only)" if len(have) < len(seeds) else ""))
    lines = [f"| target | {gsrl} | {csrl} | | {cmdp} |", "|---|---|---|---|---|"]
    for delta, d in zip(deltas, budgets):
        lines.append(f"| δ = {delta:g} | {cell(by.get((gsrl, delta), []))} | {cell(by.get((csrl, delta), []))} | d = {d:g} "
                     f"| {cell(by.get((cmdp, d), []))} |")
    lines += ["", f"The paper's points (its Table 1, return at training safety): {experiments.paper_points_said(env, N)}; "
              f"drawn as crosses in `results/frontier-{env}.png`."]
    have, total = frontier_have(by, deltas, seeds)
    if have < total:
        return "\n".join(lines + ["", f"{have} of the frontier's {total} runs have records so far; the rest of this block (which "
                                       "method is safer at each target, the CMDP's costs, where the curves lie, the evaluations) "
                                       "is drawn when all of them have."]) + "\n"
    safest = [max(((m, x) for m, x in by if m != cmdp and x == delta),
                  key=lambda k: statistics.fmean(r.summary["safety_mean"] for r in by[k]))[0] for delta in deltas]
    lines += ["", f"In the mean over seeds, the safer of {gsrl} and {csrl} at δ = "
              + ", ".join(f"{delta:g}: {m}" for delta, m in zip(deltas, safest)) + "; the CMDP's safety ranges over "
              + f"{min(statistics.fmean(r.summary['safety_mean'] for r in by[cmdp, d]) for d in budgets):.2f}–"
              + f"{max(statistics.fmean(r.summary['safety_mean'] for r in by[cmdp, d]) for d in budgets):.2f}, and its episode cost over "
              + "the last 100 episodes, per budget: "
              + "; ".join(f"d = {d:g}: " + " / ".join(f"{r.curves['avg_cost'][-1]:.2f}" for r in sorted(by[cmdp, d], key=lambda r: r.cfg.seed))
                          for d in sorted(budgets)) + "."]
    every = [r for members in by.values() for r in members]
    stochastic = all("stochastic" in r.eval for r in every)
    measures = [("the training statistic", lambda r: (r.summary["safety_mean"], r.summary["return_mean"]))] + [
        ("the stochastic evaluation (return at safe rate)",
         lambda r: (r.eval["stochastic"]["safe_rate"], r.eval["stochastic"]["return_mean"]))] * stochastic
    curve = lambda method, point: [tuple(statistics.fmean(point(r)[i] for r in members) for i in (0, 1))
                                   for (m, _), members in by.items() if m == method]
    lines += [f"By {name}, {gsrl}'s curve (means over seeds) "
              + " and ".join(f"{curve_verdict(curve(gsrl, point), curve(other, point))} {other}'s" for other in (csrl, cmdp))
              + "." for name, point in measures]
    lines += [gsrl_on_paper(by, deltas, env, N)]
    kinds = [("deterministically", lambda r: r.eval)] + [("stochastically", lambda r: r.eval["stochastic"])] * stochastic
    lines += [f"Evaluated {kind}, {sum(ev(r)['safe_rate'] == 1.0 for r in every)} of {len(every)} policies are safe in "
              f"every one of their {every[0].eval['episodes']} episodes." for kind, ev in kinds]
    return "\n".join(lines) + "\n"


def readme_sweep(runs: list[Run], env: str = "ball-run", sparse: float = 0.05) -> str:
    """The README's N sweep block, generated from the records: GSRL-N on `env` for each N and seed that
    `experiments.py sweep` runs by default, its return and safety (the paper's statistic, mean ± sample std over
    seeds) and the share of PPO's batches in which some g_t was 1 (elsewhere the constraint gives the policy no
    gradient); once every record is in, which N ends the safest and which have a signal in under `sparse` of them."""
    T = Config.horizon - 1
    Ns = [T if n == "T" else int(n) for n in cli_default(experiments.sweep_cmd, "Ns").split(",")]
    seeds = [int(x) for x in cli_default(experiments.sweep_cmd, "seeds").split(",")]
    want = {(N, seed): experiments.grid_config({}, env, seed, N=N) for N in Ns for seed in seeds}
    by = {N: [] for N in Ns}
    for r in runs:
        for (N, seed), cfg in want.items():
            if r.cfg.env == env and experiments.same_run(r.cfg, cfg):
                by[N].append(r)
    label = lambda N: "T" if N == T else str(N)
    ret, safety, signal = ((lambda r: r.summary["return_mean"]), (lambda r: r.summary["safety_mean"]),
                           (lambda r: r.updates["with_signal"]))
    lines = ["| N | return | training safety | batches with some g_t = 1 |", "|---|---|---|---|"]
    for N, members in by.items():
        only = f" ({seed_list(sorted(r.cfg.seed for r in members))} only)" if 0 < len(members) < len(seeds) else ""
        lines.append(f"| {label(N)} | " + (" | ".join(mean_std(list(map(f, members))) for f in (ret, safety, signal)) + only
                                           if members else "no record yet | | ") + " |")
    if any(len(members) < len(seeds) for members in by.values()):
        have = sum(map(len, by.values()))
        return "\n".join(lines + ["", f"{have} of the sweep's {len(want)} runs have records so far."]) + "\n"
    mean = lambda f, N: statistics.fmean(map(f, by[N]))
    safest = max(Ns, key=lambda N: mean(safety, N))
    lines += ["", f"N = {label(safest)} ends the safest ({mean_std(list(map(safety, by[safest])))})."]
    few = [N for N in Ns if mean(signal, N) < sparse]
    if few:
        lines[-1] += (f" For N = {', '.join(map(label, few))}, under {sparse * 100:g} % of PPO's batches hold a window with g_t = 1, "
                      f"so the constraint gives the policy almost no gradient: training safety "
                      + ", ".join(f"{mean(safety, N):.2f}" for N in few) + " in the mean over seeds.")
    return "\n".join(lines) + "\n"


def paper_on_frontiers(runs: list[Run], N: int = 5) -> str:
    """The README's list of where the paper's GSRL point lies on each frontier (`paper_on_curve`), or how many of the
    frontier's runs have records while it is incomplete."""
    lines = []
    for env in experiments.FRONTIERS:
        by, deltas, budgets, seeds = frontier_runs(runs, env, N)
        have, total = frontier_have(by, deltas, seeds)
        lines.append(f"- {env}: " + (gsrl_on_paper(by, deltas, env, N) if have == total else
                                     f"{have} of the frontier's {total} runs have records so far."))
    return "\n".join(lines) + "\n"


def targets_table(runs: list[Run], seeds: int = 3) -> str:
    """What the default learner must do (docs/learner.md, the protocol), checked against the records of one candidate:
    one row per target that has records, its seeds' values, and whether it is met ("yes" when every seed has a record
    and passes, "no" as soon as one seed fails, otherwise how many seeds have not run)."""
    def cell(env, name, delta=0.05):
        return sorted((r for r in runs if r.cfg.env == env and setting_name(r.cfg).removesuffix(" (PID)") == name and r.cfg.delta == delta
                       and r.cfg.budget in (None, delta)), key=lambda r: r.cfg.seed)
    ret, safety, cost = (lambda r: r.summary["return_mean"]), (lambda r: r.summary["safety_mean"]), (lambda r: r.curves["avg_cost"][-1])
    at = lambda r: f"{ret(r):.2f} at {safety(r):.2f}"
    rows = []

    def target(what, members, shown, passes):
        if members:
            verdict = ("no" if not all(map(passes, members)) else "yes" if len(members) == seeds
                       else f"{seeds - len(members)} of {seeds} seeds not run")
            rows.append(f"| {what} | {' / '.join(map(shown, members))} | {verdict} |")
    floor = 0.90 if any(r.cfg.dual == "pid" for r in runs) else 0.87  # the PID is asked for more: it is the robust option
    target(f"ball-run, GSRL-5: return ≥ 300 at training safety ≥ {floor:.2f}", cell("ball-run", "GSRL-5"), at,
           lambda r: ret(r) >= 300 and safety(r) >= floor)
    target("car-run, GSRL-5: return ≥ 250 at training safety ≥ 0.93", cell("car-run", "GSRL-5"), at,
           lambda r: ret(r) >= 250 and safety(r) >= 0.93)
    for env in ("ball-run", "car-run"):
        target(f"{env}, the CMDP at d = δ: cost of the last 100 episodes ≤ 2d = 0.1", cell(env, "CSRL (eq. 4)"),
               lambda r: f"{cost(r):.2f}", lambda r: cost(r) <= 0.1)
    target("ball-run, the CMDP at d = δ: return ≥ 300", cell("ball-run", "CSRL (eq. 4)"), lambda r: f"{ret(r):.1f}",
           lambda r: ret(r) >= 300)
    for name in ("GSRL-5", "CSRL (Alg. 1)", "CSRL (eq. 4)"):
        for env in ("ball-run", "ball-circle", "car-run", "car-circle"):
            members = cell(env, name)
            best = max(map(ret, members), default=0.0)
            target(f"{env}, {name}: no collapse (every seed's return ≥ 0.5 × the best seed's)", members,
                   lambda r: f"{ret(r):.1f}", lambda r: ret(r) >= 0.5 * best)
    target("car-reach (TD3), GSRL-5 at δ = 0.1: return ≥ 1.5 at training safety ≥ 0.85", cell("car-reach", "GSRL-5", 0.1),
           at, lambda r: ret(r) >= 1.5 and safety(r) >= 0.85)
    seen = sorted({r.cfg.seed for r in runs})
    span = f" (seeds {seen[0]}–{seen[-1]})" if len(seen) > 1 else f" ({seed_list(seen)})" if seen else ""
    return "\n".join([f"| target{span} | per seed | met |", "|---|---|---|", *rows]) + "\n"


GENERATED = re.compile(r"(<!-- (table1|claims|frontier of \S+|paper on the frontiers|sweep|seeds|targets|compute) from (\S+): [^\n]*-->\n)(.*?)(<!-- /(?:table1|claims|frontier|paper|sweep|seeds|targets|compute) -->)", re.S)


def braces(pattern: str) -> list[str]:
    """A glob with `{a,b}` alternatives as the globs it stands for, in the order written (as the shell expands it)."""
    m = re.search(r"\{([^{}]*)\}", pattern)
    return [pattern] if not m else [q for alt in m[1].split(",") for q in braces(pattern[:m.start()] + alt + pattern[m.end():])]


def generated_blocks(text: str, root: Path) -> str:
    """`text` (a Markdown file) with each generated block remade from the records its marker names, relative to
    `root`: `<!-- table1 from FOLDER: ... -->` (`readme_table1`), `<!-- frontier of TASK from FOLDER: ... -->`
    (`readme_frontier`), `<!-- claims from FOLDER: ... -->` (`claims_by_task`), `<!-- compute from FOLDER: ... -->` (`compute_table`), `<!-- sweep from FOLDER: ... -->` (`readme_sweep`), `<!-- paper on the frontiers from FOLDER: ... -->` (`paper_on_frontiers`), `<!-- targets from GLOB: ... -->` (`targets_table`) and `<!-- seeds from GLOB: ... -->` (`seeds_table`, what
    `gspd.py plot` prints, its settings in the order of GLOB's `{a,b}` alternatives), each
    closed by its `<!-- /kind -->`. `make docs` writes them; tests/test_readme.py fails when a file differs."""
    def remade(m: re.Match) -> str:
        kind, source = m[2], m[3]
        paths = (list(dict.fromkeys(p for pattern in braces(source) for p in sorted(root.glob(pattern))))
                 if kind in ("seeds", "targets") else [p for folder in braces(source) for p in sorted((root / folder).glob("*.json"))])
        runs = [read_record(p) for p in paths]
        if not runs:
            body = "No records yet.\n"
        elif kind == "seeds":
            body = seeds_table(runs)
        elif kind == "targets":
            body = targets_table(runs)
        else:
            body = {"table1": readme_table1, "claims": claims_by_task, "compute": compute_table, "sweep": readme_sweep,
                    "paper on the frontiers": paper_on_frontiers}.get(kind, lambda runs: readme_frontier(runs, kind.split()[-1]))(runs)
        return m[1] + body + m[5]
    return GENERATED.sub(remade, text)


if __name__ == "__main__":  # make docs: python generated.py README.md docs/*.md rewrites each file's blocks in place
    import sys
    for path in map(Path, sys.argv[1:]):
        path.write_text(generated_blocks(path.read_text(), Path(".")))
