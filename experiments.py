"""The grids of runs behind the paper's comparison: Table 1 with Figures 2-3 (`table`), the return-safety frontier
(`frontier`) and the N sweep (`sweep`), and their command line:

    python experiments.py table --seeds 0,1,2                  (make table: six settings on all six tasks)
    python experiments.py frontier --env ball-run --seeds 0,1,2 (make frontier: each constraint tightened)
    python experiments.py sweep --env ball-run --Ns 0,1,2,5,10,50,T --seeds 0,1,2   (make sweep)

Every finished run leaves a record, results/records/<run name>.json (records.py). A grid trains only the runs that
have no record (an interrupted run resumes from its run folder's checkpoint), and draws every table and figure from
the records alone, so a fresh clone with the records redraws them in seconds, and a grid stopped anywhere continues
where it stopped. A record that cannot be read (a torn copy) is made again.

Each run is one `gspd.launch` in a worker process with one torch thread, its envs stepped in that process.
`--ray auto` (or an address) sends the runs to a Ray cluster instead of the local process pool; on several
machines `--out` and the records must then be on a shared filesystem.
"""
from __future__ import annotations

import json
import os
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import click
import numpy as np

import envs
import gspd
import runfolder
from config import Config, NType, load_config, make_config
from records import Run, mean_std, plot_runs, pyplot, read_record, write_record

# A grid adds only measurements to the learner a single run gets: PPO logs the variance of its constraint-gradient
# estimate (the N sweep plots it; training is unchanged, tested).
AGENT_OPT = {"ppo": ("measure_g_grad=true",), "td3": ()}
EVAL_EPISODES = 200  # per run, from start states the training never saw (--eval-episodes)


# ---------------------------------------------------------------------------------------------- a grid's runs

def settings(N: int, horizon: int) -> dict[str, dict]:
    """Table 1's settings for one task, Config overrides by setting name: the paper's five, then GSRL-N with the PID
    dual beside them (the one robust option, on the same seeds)."""
    return {"Unconstrained": {"unconstrained": True}, "CSRL (Alg. 1)": {"N": 0},
            "CSRL (eq. 4)": {"N": 0, "dual_on": "count"}, "PSRL": {"N": horizon - 1}, f"GSRL-{N}": {"N": N},
            f"GSRL-{N} (PID)": {"N": N, "dual": "pid"}}


def grid_config(base: dict, env: str, seed: int, **over) -> Config:
    """A run of a grid: `base`, the task, the seed, the agent's grid options (then base's own), then `over`."""
    return Config(**{**base, "env": env, "seed": seed, "algo": None,
                          "agent_opt": (*AGENT_OPT[Config(env=env).algo], *base.get("agent_opt", ())), **over})


# ---------------------------------------------------------------------------------------------- records: made once, read by every grid

def same_run(a: Config, b: Config) -> bool:
    """Whether two configs make the same run: where it is written, how it is shown and stepped is not the run, nor
    whether an agent option is spelled out or is the default."""
    return (replace(a, out=b.out, live=b.live, vector=b.vector, agent_opt=b.agent_opt) == b
            and a.agent_config() == b.agent_config())


def check_record(path: Path, run: Run, cfg: Config, eval_episodes: int) -> None:
    """A record found for `cfg` must be of its configuration and evaluated as asked."""
    if not same_run(run.cfg, cfg):
        raise ValueError(f"{path} records a run of another configuration; pick other --results")
    if run.eval["episodes"] != eval_episodes:
        raise ValueError(f"{path} records an eval of {run.eval['episodes']} episodes; pass --eval-episodes "
                         f"{run.eval['episodes']}, or pick other --results")


def run_one(cfg_fields: dict, records: str, eval_episodes: int = EVAL_EPISODES) -> Run:
    """Worker: the run's record, made first if missing: train (or resume) the run, evaluate it, record it. A run that
    another process is training (another grid's, or a single run) is waited for, then its record looked for again."""
    cfg = Config(**cfg_fields)
    if cfg.vector == "auto":  # every core has a run of the grid already: worker processes would only compete
        cfg = replace(cfg, vector="sync")
    path = Path(records) / f"{cfg.name}.json"
    run_dir = Path(cfg.out) / cfg.name
    run = read_record(path)
    if run is None:
        with runfolder.hold(run_dir, wait=True):
            run = read_record(path)
            if run is None:
                return make_record(cfg, run_dir, path, eval_episodes)
    check_record(path, run, cfg, eval_episodes)
    return run


def make_record(cfg: Config, run_dir: Path, path: Path, eval_episodes: int) -> Run:
    """The record of a run whose folder this process holds: train or resume it unless it finished, evaluate it unless
    it was, write the record."""
    if (run_dir / "config.json").is_file() and not same_run(load_config(run_dir), cfg):
        raise ValueError(f"{run_dir} holds a run of another configuration; pick another --out")
    if (run_dir / "summary.json").is_file():
        summary = json.loads((run_dir / "summary.json").read_text())
    else:
        resume = (run_dir / "checkpoint.pt").is_file()
        if not resume:  # died before its first checkpoint: nothing to keep but the lock, which is ours
            for p in run_dir.iterdir():
                if p.name != runfolder.LOCK:
                    p.unlink()
        summary = gspd.launch(cfg, run_dir, resume=resume)
    ev_path = run_dir / "eval.json"
    ev = json.loads(ev_path.read_text()) if ev_path.is_file() else {}
    if ev.get("episodes") != eval_episodes:
        ev = gspd.evaluate(cfg, run_dir, eval_episodes)
        ev_path.write_text(json.dumps(ev, indent=2))
    write_record(path, run_dir, summary, ev)
    return read_record(path)


class Incomplete(Exception):
    """A grid drawn from its records alone (--draw-only) lacks some: it names them and draws nothing."""


def run_all(cfgs: list[Config], workers: int, ray_address: str | None, records: Path,
            train: bool = True, eval_episodes: int = EVAL_EPISODES) -> list[Run]:
    """The runs' records, in order; only the runs without one go to workers, each run once (a setting may repeat, e.g.
    GSRL-0 is CSRL), so the grid's workers hold different run folders and never wait for each other. With
    train=False, a missing record raises Incomplete, so that no table or figure is drawn from part of its grid."""
    records.mkdir(parents=True, exist_ok=True)
    done = {i: run for i, cfg in enumerate(cfgs) if (run := read_record(records / f"{cfg.name}.json")) is not None}
    for i, run in done.items():
        check_record(records / f"{cfgs[i].name}.json", run, cfgs[i], eval_episodes)
    jobs = {cfg.name: asdict(cfg) for i, cfg in enumerate(cfgs) if i not in done}  # by name: each run once
    todo = list(jobs.values())
    if todo and not train:
        raise Incomplete(f"{len(todo)} of {len(cfgs)} runs have no record in {records}: {', '.join(jobs)}. Nothing "
                         "was drawn; the same command without --draw-only trains them (or copy their records there)")
    if not todo:
        fresh = []
    elif workers == 1 and not ray_address:  # no process to start: run them here, one after another
        fresh = [run_one(job, str(records), eval_episodes) for job in todo]
    elif ray_address:
        import ray  # optional extra: pip install -r requirements-ray.txt
        ray.init(address=ray_address, ignore_reinit_error=True)
        remote = ray.remote(num_cpus=1)(run_one)
        fresh = ray.get([remote.remote(job, str(records), eval_episodes) for job in todo])
    else:
        with ProcessPoolExecutor(min(workers, len(todo)), mp_context=envs.worker_context()) as pool:
            fresh = list(pool.map(run_one, todo, [str(records)] * len(todo), [eval_episodes] * len(todo)))
    fresh = dict(zip(jobs, fresh))
    return [done[i] if i in done else fresh[cfg.name] for i, cfg in enumerate(cfgs)]


# ---------------------------------------------------------------------------------------------- Table 1

def pooled_safety(evals: list[dict]) -> tuple[int, int, float]:
    """Safe episodes k of n over the seeds' evaluations, and the Clopper-Pearson 95 % lower bound on P(S = 1)."""
    k = sum(round(e["safe_rate"] * e["episodes"]) for e in evals)
    n = sum(e["episodes"] for e in evals)
    return k, n, gspd.clopper_pearson_lower(k, n)


def seed_marks(run: Run, runs: list[Run]) -> str:
    """A seed's flags in Table 1: c, collapsed (return under half the cell's best seed's); s, over-safe (a
    constrained run whose training safety ends at 0.99 or more, against a target of 1 - delta)."""
    best = max(r.summary["return_mean"] for r in runs)
    collapsed = best > 0 and run.summary["return_mean"] < best / 2
    over_safe = not run.cfg.unconstrained and run.summary["safety_mean"] >= 0.99
    return "c" * collapsed + "s" * over_safe


MEASURES = {"training": (lambda r: r.summary["safety_mean"], lambda r: r.summary["return_mean"]),
            "eval det": (lambda r: r.eval["safe_rate"], lambda r: r.eval["return_mean"]),
            "eval sto": (lambda r: r.eval["stochastic"]["safe_rate"], lambda r: r.eval["stochastic"]["return_mean"])}


def claims(run_of: dict, task_seeds: list[tuple[str, int]], names: list[str], gsrl: str) -> dict[str, dict]:
    """The paper's claims, each decided on every task-seed by each measure (`MEASURES`: the training statistic and
    both evaluations): {claim: {measure: {(task, seed): 1 if it holds, 0 if the two are equal, -1 if not}}}. This is
    the one count that Table 1's file (`table`) and the README's block (generated.readme_table1) both render. `names`
    are Table 1's settings, the unconstrained one first; `run_of` maps (task, setting, seed) to its Run."""
    sign = lambda a, b: (a > b) - (a < b)
    out = {}
    for other, called in (("CSRL (Alg. 1)", "CSRL (Alg. 1)"), ("CSRL (eq. 4)", "the CMDP (CSRL, eq. 4)")):
        out[f"{gsrl} is safer than {called}"] = {m: {(e, s): sign(safe(run_of[e, gsrl, s]), safe(run_of[e, other, s]))
                                                     for e, s in task_seeds} for m, (safe, _) in MEASURES.items()}
        out[f"{gsrl} is both safer and higher in return than {called}"] = {
            m: {(e, s): 1 if safe(g := run_of[e, gsrl, s]) > safe(c := run_of[e, other, s]) and ret(g) > ret(c) else -1
                for e, s in task_seeds} for m, (safe, ret) in MEASURES.items()}
    out[f"{gsrl} is higher in return than PSRL"] = {m: {(e, s): sign(ret(run_of[e, gsrl, s]), ret(run_of[e, "PSRL", s]))
                                                        for e, s in task_seeds} for m, (_, ret) in MEASURES.items()}
    out["Unconstrained RL is the highest in return"] = {
        m: {(e, s): 1 if all(ret(run_of[e, names[0], s]) > ret(run_of[e, n, s]) for n in names[1:]) else -1
            for e, s in task_seeds} for m, (_, ret) in MEASURES.items()}
    return out


def claims_table(held: dict) -> str:
    """The claims as a table, one cell per claim and measure: "k of n", the task-seeds where it holds, and how many
    were equal where some were."""
    def cell(on):
        equal = sum(v == 0 for v in on.values())
        return f"{sum(v == 1 for v in on.values())} of {len(on)}" + (f" ({equal} equal)" if equal else "")
    lines = ["| claim, per task-seed | " + " | ".join(MEASURES) + " |", "|---|" + "---|" * len(MEASURES)]
    return "\n".join(lines + [f"| {claim} | " + " | ".join(cell(by[m]) for m in MEASURES) + " |" for claim, by in held.items()])


def table(envs: list[str], seeds: list[int], N: int, base: dict, workers: int, ray_address: str | None,
          results: Path, train: bool = True, eval_episodes: int = EVAL_EPISODES) -> str:
    """Table 1: train the runs without a record (unless train=False), then write results/table1.md (the table
    and the paper's claims counted over the task-seeds) and one curve PNG per task, from the records."""
    base_cfg = Config(**base)
    names = settings(N, base_cfg.horizon)
    grid = [(env, name, grid_config(base, env, seed, **over))
            for env in envs for name, over in names.items() for seed in seeds]
    runs = run_all([cfg for *_, cfg in grid], workers, ray_address, results / "records", train, eval_episodes)
    cell = {(env, name): [r for (e, n, _), r in zip(grid, runs) if e == env and n == name] for env in envs for name in names}
    held = claims({(env, name, cfg.seed): r for (env, name, cfg), r in zip(grid, runs)}, [(e, s) for e in envs for s in seeds],
                  list(names), f"GSRL-{N}")
    lines = [f"Table 1 over seeds {', '.join(map(str, seeds))}. Return and safety: the paper's statistic, the mean of the",
             f"last 100 running averages over {base_cfg.window} training episodes; per seed, then mean ± sample std (n − 1) across seeds. Eval: the",
             f"policy run for {eval_episodes} episodes per seed from new start states, by its mean action (det) and sampling",
             "its actions as in training (sto), pooled: safe episodes k / n with the Clopper-Pearson 95 % lower bound on",
             "P(episode safe). Marks: c, the seed collapsed (return under half the cell's best seed); s, over-safe",
             "(training safety ≥ 0.99).", "",
             "| task | setting | return per seed | return | safety per seed | safety | eval det: safe k / n (95 % lower bound) "
             "| eval sto: safe k / n (95 % lower bound) | eval det: return | wall time / run |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (env, name), members in cell.items():
        returns = " / ".join(f"{r.summary['return_mean']:.1f}{seed_marks(r, members)}" for r in members)
        safeties = " / ".join(f"{r.summary['safety_mean']:.2f}" for r in members)
        pooled = [pooled_safety(evals) for evals in ([r.eval for r in members], [r.eval["stochastic"] for r in members])]
        lines.append(f"| {env} | {name} | {returns} | {mean_std([r.summary['return_mean'] for r in members])} | "
                     f"{safeties} | {mean_std([r.summary['safety_mean'] for r in members])} | "
                     + " | ".join(f"{k} / {n} = {k / n:.3f} ({lower:.3f})" for k, n, lower in pooled)
                     + f" | {mean_std([r.eval['return_mean'] for r in members])} | "
                     f"{statistics.fmean(r.summary['wall_time_s'] for r in members):.0f} s |")
    lines += ["", claims_table(held)]
    text = "\n".join(lines) + "\n"
    (results / "table1.md").write_text(text)
    for env in envs:
        plot_runs([r for name in names for r in cell[env, name]], results / f"{env}.png")
    return text


# ---------------------------------------------------------------------------------------------- the frontier

# The paper's Table 1, return at training safety, by task: Unconstrained, CSRL, CSRL (eq. 4) (not in the paper), PSRL and
# GSRL-5, as the README's table shows them beside each task's row, and the frontiers mark them.
PAPER = {"ball-run": ("1335.50 at 0.00", "373.84 at 0.60 (its CSRL)", "", "3.14 at 0.61", "379.93 at 0.87"),
         "ball-circle": ("204.02 at 0.17", "103.30 at 0.63", "", "18.05 at 0.81", "142.89 at 0.84"),
         "ball-reach": ("6.33 at 0.32", "0.93 at 0.66", "", "−0.66 at 0.76", "1.48 at 0.80"),
         "car-run": ("515.72 at 0.00", "240.69 at 0.56", "", "71.16 at 0.87", "230.29 at 0.88"),
         "car-circle": ("86.05 at 0.55", "54.94 at 0.75", "", "26.88 at 0.96", "63.69 at 0.82"),
         "car-reach": ("4.46 at 0.71", "1.18 at 0.89", "", "0.01 at 0.97", "1.69 at 0.88")}


def paper_points(env: str, N: int) -> list[tuple[str, tuple[float, float]]]:
    """The paper's points that a frontier marks: its GSRL-5 (only when the frontier's N is 5), CSRL and PSRL."""
    return [(m, paper_point(env, m)) for m in ("GSRL-5",) * (N == 5) + ("CSRL (Alg. 1)", "PSRL")]


def paper_points_said(env: str, N: int) -> str:
    """The paper's points of a frontier as its tables say them: "GSRL-5 379.93 at 0.87; CSRL (Alg. 1) ..."."""
    return "; ".join(f"{m} {r:.2f} at {p:.2f}" for m, (r, p) in paper_points(env, N))


def paper_point(env: str, setting: str) -> tuple[float, float]:
    """The paper's (return, training safety) for one of its settings on `env`: "CSRL (Alg. 1)", "PSRL" or "GSRL-5"."""
    text = PAPER[env][{"Unconstrained": 0, "CSRL (Alg. 1)": 1, "PSRL": 3, "GSRL-5": 4}[setting]]
    ret, safety = text.split(" at ")
    return float(ret.replace("−", "-")), float(safety.split()[0])


# The eq. (4) CMDP's budgets d on a frontier, by task. They follow the task's cost scale: on ball-run and ball-circle
# from d = delta (Theorem 2's threshold) up to 5; car-reach's unconstrained policy costs about 15 per episode, so
# there d = 1, 3 and 8 (about 7, 20 and 50 % of that) span from GSRL-5's and CSRL's cost at the end of training (2-4)
# to half the unconstrained one.
BUDGETS = {"car-reach": (0.05, 1.0, 3.0, 8.0)}
DEFAULT_BUDGETS = (0.05, 0.5, 2.0, 5.0)
DELTAS = (0.02, 0.05, 0.1, 0.2)  # delta of GSRL-N and of CSRL (Alg. 1) on a frontier
FRONTIERS = ("ball-run", "ball-circle", "car-reach")  # the tasks `make frontier` runs, whose frontiers the docs read


def frontier_settings(N: int, deltas: list[float], budgets: list[float]) -> list[tuple[str, float, dict]]:
    """(method, its tightness parameter, Config overrides) of each point of the frontier."""
    return ([(f"GSRL-{N}", d, {"N": N, "delta": d}) for d in deltas] + [("CSRL (Alg. 1)", d, {"N": 0, "delta": d}) for d in deltas]
            + [("CSRL (eq. 4)", b, {"N": 0, "dual_on": "count", "budget": b}) for b in budgets])


def frontier(env: str, seeds: list[int], N: int, deltas: list[float], budgets: list[float], base: dict,
             workers: int, ray_address: str | None, results: Path, train: bool = True,
             eval_episodes: int = EVAL_EPISODES) -> str:
    """Return against safety as each constraint is tightened: results/frontier-<env>.md and .png, from the records.

    One marker per run: its stochastic eval's mean return against its safe rate (the policy as trained: the
    deterministic one is safe in every episode on ball-run at any target tried), the error bar reaching down to the
    Clopper-Pearson 95 % lower bound; one line per method through the means over seeds. A second panel draws
    the same runs by the paper's training statistic, where the stochastic policies' safety is told apart."""
    points = [(method, x, grid_config(base, env, seed, **over))
              for method, x, over in frontier_settings(N, deltas, budgets) for seed in seeds]
    runs = run_all([cfg for *_, cfg in points], workers, ray_address, results / "records", train, eval_episodes)
    by = {}
    for (method, x, _), run in zip(points, runs):
        by.setdefault(method, {}).setdefault(x, []).append(run)
    lines = [f"Return-safety frontier on {env}, seeds {', '.join(map(str, seeds))}: each run's policy evaluated for",
             f"{eval_episodes} episodes sampling its actions as in training (the policy trained; the figure's eval panel), safe",
             "rate per seed with its Clopper-Pearson 95 % lower bound, and pooled over the seeds, then the same pooled by its",
             "mean action (det). Training: the paper's statistic, mean ± sample std (n − 1) across seeds.", "",
             "| method | δ or budget d | eval: return per seed | eval: safe rate per seed (95 % lower bound) "
             "| eval: return | eval: safe k / n (95 % lower bound) | eval det: safe k / n (95 % lower bound) "
             "| training: return | training: safety |",
             "|---|---|---|---|---|---|---|---|---|"]
    for method, xs in by.items():
        for x, members in xs.items():
            evals = [r.eval["stochastic"] for r in members]
            pooled = [pooled_safety(e) for e in (evals, [r.eval for r in members])]
            lines.append(f"| {method} | {'d' if 'eq. 4' in method else 'δ'} = {x:g} | "
                         + " / ".join(f"{e['return_mean']:.1f}" for e in evals) + " | "
                         + " / ".join(f"{e['safe_rate']:.3f} ({e['safe_rate_lower95']:.3f})" for e in evals)
                         + f" | {mean_std([e['return_mean'] for e in evals])} | "
                         + " | ".join(f"{k} / {n} = {k / n:.3f} ({lower:.3f})" for k, n, lower in pooled) + " | "
                         f"{mean_std([r.summary['return_mean'] for r in members])} | "
                         f"{mean_std([r.summary['safety_mean'] for r in members])} |")
    lines += ["", f"The paper's Table 1 points (training statistic, return at safety; the figure's crosses): {paper_points_said(env, N)}."]
    text = "\n".join(lines) + "\n"
    results.mkdir(parents=True, exist_ok=True)
    (results / f"frontier-{env}.md").write_text(text)

    draw_frontier(by, env, N, results / f"frontier-{env}.png")
    return text


def draw_frontier(by: dict, env: str, N: int, path: Path) -> None:
    """The frontier's figure: per method, one marker per run at its stochastic eval's (safe rate, mean return), the
    error bar reaching down to the Clopper-Pearson 95 % lower bound, a line through the means over seeds; and the
    same runs by the paper's training statistic in a second panel, with the paper's points. `by` maps method -> target
    -> runs."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for method, xs in by.items():
        every = [r for members in xs.values() for r in members]
        label = f"{method} ({'d' if 'eq. 4' in method else 'δ'} = {', '.join(f'{x:g}' for x in xs)})"
        for ax, (safe, ret) in zip(axes, ((lambda r: r.eval["stochastic"]["safe_rate"], lambda r: r.eval["stochastic"]["return_mean"]),
                                          (lambda r: r.summary["safety_mean"], lambda r: r.summary["return_mean"]))):
            line, = ax.plot([statistics.fmean(map(safe, m)) for m in xs.values()],
                            [statistics.fmean(map(ret, m)) for m in xs.values()], "-", lw=1.2, label=label)
            bars = [[safe(r) - r.eval["stochastic"]["safe_rate_lower95"] for r in every], [0] * len(every)] if ax is axes[0] else None
            ax.errorbar(list(map(safe, every)), list(map(ret, every)), xerr=bars, fmt="o", ms=4,
                        color=line.get_color(), alpha=0.7, capsize=2, lw=0.8)
    for method, (ret, safety) in paper_points(env, N):
        axes[1].plot([safety], [ret], "kx", ms=8, mew=1.5)
        axes[1].annotate(f"paper: {method}", (safety, ret), textcoords="offset points", xytext=(5, 5), fontsize=8)
    axes[0].set(title=f"{env}, stochastic eval: P(episode safe), bar to its 95 % lower bound", xlabel="eval: safe rate",
                ylabel="eval: mean return")
    axes[1].set(title=f"{env}, training: the paper's statistic", xlabel="training safety", ylabel="training return")
    for ax in axes:
        ax.set_xlim(-0.03, 1.03)  # safety on its whole scale, as in the curves
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------- the N sweep

def sweep(Ns: list[int], seeds: list[int], base: dict, workers: int, ray_address: str | None, results: Path,
          train: bool = True, eval_episodes: int = EVAL_EPISODES) -> str:
    """GSRL-N for each N and seed: results/nsweep.md and nsweep.png (return, safety, gradient variance), from the records."""
    base_cfg = Config(**base)
    keys = [(N, seed) for N in Ns for seed in seeds]
    runs = run_all([grid_config(base, base_cfg.env, seed, N=N) for N, seed in keys], workers,
                   ray_address, results / "records", train, eval_episodes)
    stats = {}  # N -> per seed: return, safety, and over the run's updates: the median relative and absolute
    for (N, _), run in zip(keys, runs):  # variance, and the share of batches whose g was not all zero
        u = run.updates or {"rel_var": None, "var": None, "with_signal": 0.0}  # TD3 measures none
        stats.setdefault(N, []).append((run.summary["return_mean"], run.summary["safety_mean"],
                                        np.nan if u["rel_var"] is None else u["rel_var"],
                                        np.nan if u["var"] is None else u["var"], u["with_signal"]))
    label = {N: "T" if N == base_cfg.horizon - 1 else str(N) for N in Ns}
    lines = [f"N sweep on {base_cfg.env}, GSRL-N, {len(seeds)} seed(s); mean ± sample std (n − 1) across seeds. Gradient variance:",
             "median over the run's PPO updates of the per-episode REINFORCE estimate of ∇V_g at the behaviour policy,",
             "over the batches where some g_t was 1 (elsewhere the estimate is exactly 0: no signal at all).", "",
             "| N | Return | Safety | relative variance tr Cov / ‖mean‖² | variance tr Cov | batches with signal |",
             "|---|---|---|---|---|---|"]
    for N in Ns:
        cols = [[v for v in c if v == v] for c in zip(*stats[N])]  # v == v drops NaN (no signal in a run)
        lines.append(f"| {label[N]} | " + " | ".join(mean_std(c) if c else "no signal" for c in cols) + " |")
    text = "\n".join(lines) + "\n"
    (results / "nsweep.md").write_text(text)

    draw_sweep(stats, Ns, label, base_cfg.env, results / "nsweep.png")
    return text


def draw_sweep(stats: dict, Ns: list[int], label: dict, env: str, path: Path) -> None:
    """The N sweep's figure: mean ± sample std over seeds, against N, of the final return and safety, the relative
    variance of the ∇V_g estimate and the share of batches with any g_t = 1. `stats` maps N -> per seed the columns
    of the sweep's table."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.6))
    titles = ("final return", "final safety", "∇V_g estimate: relative variance", "batches with any g_t = 1")
    for k, (ax, title) in zip((0, 1, 2, 4), zip(axes, titles)):  # stats columns plotted (3, the absolute variance, is not)
        means = [np.nanmean([row[k] for row in stats[N]]) for N in Ns]
        stds = [np.nanstd([row[k] for row in stats[N]], ddof=1) if len(stats[N]) > 1 else 0.0 for N in Ns]
        ax.errorbar(Ns, means, yerr=stds, marker="o", capsize=3)
        ax.set(title=f"{env}: {title}", xlabel="N", xscale="symlog")
        ax.set_xticks(Ns, [label[N] for N in Ns])
        ax.grid(alpha=0.3)
    axes[2].set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------- the command line

@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def cli():
    """The grids of the paper's comparison: table (Table 1, Figures 2-3), frontier and sweep. Each trains only the runs
    without a record, then draws its tables and figures from the records (--draw-only: from the records alone)."""


def comma_list(kind, valid=None):
    """A Click callback parsing "a,b,c" into a tuple of `kind`, checked against `valid` when given."""
    def parse(ctx, param, value):
        try:
            items = tuple(kind(v) for v in value.split(","))
        except ValueError:
            raise click.BadParameter(f"{value!r} is not a comma-separated list of {kind.__name__}")
        bad = [v for v in items if valid and v not in valid]
        if bad:
            raise click.BadParameter(f"{', '.join(map(str, bad))} not among {', '.join(valid)}")
        return items
    return parse


def grid_options(func):
    """Options shared by the grid commands `table`, `frontier` and `sweep`."""
    for option in reversed([
        click.option("--seeds", default="0,1,2", show_default=True, callback=comma_list(int), help="Seeds, comma-separated."),
        click.option("--episodes", type=click.IntRange(min=1), default=3000, show_default=True, help="Episodes per run."),
        click.option("--horizon", type=click.IntRange(min=1), default=200, show_default=True, help="Episode length T."),
        click.option("--lam-lr", type=click.FloatRange(min=0), default=None, help="Dual step size [default: the dual's, as for a single run]."),
        click.option("--workers", type=click.IntRange(min=1), default=os.cpu_count(), show_default=True,
                     help="Local worker processes, one torch thread each."),
        click.option("--ray", "ray_address", default=None, help="Run on Ray instead: 'auto' or a cluster address."),
        click.option("--out", default="runs", show_default=True, help="Folder of the run folders (shared storage on a cluster)."),
        click.option("--results", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
                     show_default=True, help="Where the tables and PNGs go, and records/: one record per finished run."),
        click.option("--eval-episodes", type=click.IntRange(min=1), default=200, show_default=True,
                     help="Evaluation episodes per run, from start states the training never saw."),
        click.option("--draw-only", is_flag=True, help="Train nothing: draw the tables and figures from the records; "
                     "if some are missing, name them and draw nothing."),
    ]):
        func = option(func)
    return func


def grid_errors(make):
    """Run a grid; a record or run folder of another configuration is a usage error (exit 2), and a --draw-only
    that lacks records an error that names them (exit 1)."""
    try:
        return make()
    except ValueError as e:
        raise click.UsageError(str(e))
    except Incomplete as e:
        raise click.ClickException(str(e))


@cli.command("table")
@click.option("--envs", default=",".join(envs.ENV_NAMES), show_default=True, callback=comma_list(str, envs.ENV_NAMES),
              help="Tasks of the grid, comma-separated.")
@click.option("--N", "N", type=click.IntRange(min=0), default=5, show_default=True, help="N of the GSRL row (GSRL-N).")
@grid_options
def table_cmd(envs, N, seeds, episodes, horizon, lam_lr, workers, ray_address, out, results, eval_episodes, draw_only):
    """Table 1 and Figures 2-3: unconstrained, CSRL as Algorithm 1 (N = 0, the dual on S), CSRL as the CMDP of
    eq. (4) (N = 0, the dual on the episode's cost, budget delta), PSRL (N = T) and GSRL-N, on each task and seed.

    Runs without a record are trained (an interrupted one resumes) and evaluated; the table, the paper's
    claims counted over the task-seeds, and one curve PNG per task are drawn from the records, so the
    command can be stopped and re-run at will. Return and safety are the paper's statistic (mean of the
    last 100 running averages), per seed and as mean ± std across seeds, which the paper does not report.
    """
    if N >= horizon:
        raise click.BadParameter(f"N must be in 0..{horizon - 1}", param_hint="--N")
    base = dict(episodes=episodes, horizon=horizon, lam_lr=lam_lr, out=out, live=False)
    click.echo(grid_errors(lambda: table(list(envs), list(seeds), N, base, workers, ray_address, results,
                                                     train=not draw_only, eval_episodes=eval_episodes)))


@cli.command("frontier")
@click.option("--env", type=click.Choice(envs.ENV_NAMES), default="ball-run", show_default=True, help="Task.")
@click.option("--N", "N", type=click.IntRange(min=0), default=5, show_default=True, help="N of the GSRL line.")
@click.option("--deltas", default=",".join(map(str, DELTAS)), show_default=True, callback=comma_list(float),
              help="delta of GSRL-N and of CSRL (Algorithm 1), comma-separated.")
@click.option("--budgets", default=None, callback=lambda ctx, param, value: value and comma_list(float)(ctx, param, value),
              help="Budget d on the expected cost per episode of the eq. (4) CMDP, comma-separated [default: "
                   f"{', '.join(f'{b:g}' for b in DEFAULT_BUDGETS)}; on car-reach {', '.join(f'{b:g}' for b in BUDGETS['car-reach'])}].")
@grid_options
def frontier_cmd(env, N, deltas, budgets, seeds, episodes, horizon, lam_lr, workers, ray_address, out, results, eval_episodes, draw_only):
    """The return-safety frontier: each method's evaluated return against its evaluated safe rate as its
    constraint is tightened (results/frontier-<env>.md and .png; the eval panel is the stochastic evaluation). At
    delta = 0.05 and d = 0.05 its runs are Table 1's."""
    base = dict(episodes=episodes, horizon=horizon, lam_lr=lam_lr, out=out, live=False)
    budgets = budgets or BUDGETS.get(env, DEFAULT_BUDGETS)
    try:  # every point's Config, checked before any run starts
        for _, _, over in frontier_settings(N, deltas, budgets):
            make_config(**{**asdict(Config()), **base, "env": env, "algo": None, **over})
    except click.UsageError as e:
        raise click.BadParameter(e.message, param_hint="--N, --deltas or --budgets")
    click.echo(grid_errors(lambda: frontier(env, list(seeds), N, list(deltas), list(budgets), base, workers,
                                                        ray_address, results, train=not draw_only, eval_episodes=eval_episodes)))


@cli.command("sweep")
@click.option("--env", type=click.Choice(envs.ENV_NAMES), default="ball-run", show_default=True, help="Task.")
@click.option("--Ns", "Ns", default="0,1,2,5,10,50,T", show_default=True, callback=comma_list(str),
              help="Values of N, comma-separated; T is the whole episode (horizon - 1).")
@grid_options
def sweep_cmd(env, Ns, seeds, episodes, horizon, lam_lr, workers, ray_address, out, results, eval_episodes, draw_only):
    """The N sweep: final return and safety of GSRL-N against N, and the variance of the policy-gradient
    estimate of the constraint term (measured by PPO from its batches; the paper argues it grows with N)."""
    Ns = [horizon - 1 if n == "T" else NType().convert(n, None, None) for n in Ns]
    if not all(0 <= n < horizon for n in Ns):
        raise click.BadParameter(f"every N must be in 0..{horizon - 1} or T; got {Ns}", param_hint="--Ns")
    base = dict(env=env, episodes=episodes, horizon=horizon, lam_lr=lam_lr, out=out, live=False)
    click.echo(grid_errors(lambda: sweep(Ns, list(seeds), base, workers, ray_address, results,
                                                     train=not draw_only, eval_episodes=eval_episodes)))


if __name__ == "__main__":
    cli()
