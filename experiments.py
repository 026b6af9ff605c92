"""The paper's comparison (Table 1, Figures 2-3) and the N sweep, as grids of independent gspd runs.

    python gspd.py table --envs ball-run,ball-circle --seeds 0,1,2      (make table: all six tasks)
    python gspd.py sweep --env ball-run --Ns 0,1,2,5,10,50,T --seeds 0,1,2

Each run is one `gspd.launch` in a worker process with one torch thread, its envs stepped in that
process; a finished run (its summary.json exists) is read back, an interrupted one resumes from its
checkpoint. `--ray auto` (or an address) sends the runs to a Ray cluster instead of the local process
pool; on several machines `--out` must then be a shared filesystem, since every worker writes its run
folder there.
"""
from __future__ import annotations

import json
import shutil
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from multiprocessing import get_context
from pathlib import Path

import gspd


# PPO logs the variance of its constraint-gradient estimate (the N sweep plots it; training is unchanged).
# TD3 takes one gradient step per 4 env steps: at the default of 1 per step a 600k-step car-reach run costs
# about 11 minutes on this 2-core machine (885 steps/s, make bench-train), against 6.5 at 0.25 (README, "Results").
AGENT_OPT = {"ppo": ("measure_g_grad=true",), "td3": ("updates_per_step=0.25",)}


def settings(N: int, horizon: int) -> dict[str, dict]:
    """The four rows of Table 1 for one task: Config overrides by setting name."""
    return {"Unconstrained": {"unconstrained": True}, "CSRL": {"N": 0}, "PSRL": {"N": horizon - 1},
            f"GSRL-{N}": {"N": N}}


def run_one(cfg_fields: dict) -> dict:
    """Worker: run (or resume, or read back) one gspd run; return its summary plus where it lives."""
    cfg = gspd.Config(**cfg_fields)
    if cfg.vector == "auto":  # every core has a run of the grid already: worker processes would only compete
        cfg = replace(cfg, vector="sync")
    run_dir = Path(cfg.out) / cfg.name
    if run_dir.exists() and replace(gspd.load_config(run_dir), live=cfg.live, vector=cfg.vector) != cfg:  # how a run is shown or stepped is not the run
        raise ValueError(f"{run_dir} holds a run of another configuration; pick another --out")
    if (run_dir / "summary.json").is_file():
        summary = json.loads((run_dir / "summary.json").read_text())
    else:
        resume = (run_dir / "checkpoint.pt").is_file()
        if run_dir.exists() and not resume:  # died before its first checkpoint: nothing to keep
            shutil.rmtree(run_dir)
        summary = gspd.launch(cfg, run_dir, resume=resume)
    return {**summary, "run_dir": str(run_dir)}


def run_all(cfgs: list[gspd.Config], workers: int, ray_address: str | None) -> list[dict]:
    """Summaries of all runs, in order; only the unfinished ones go to workers."""
    done = {i: run_one(asdict(cfg)) for i, cfg in enumerate(cfgs) if (Path(cfg.out) / cfg.name / "summary.json").is_file()}
    todo = [asdict(cfg) for i, cfg in enumerate(cfgs) if i not in done]
    if not todo:
        fresh = []
    elif ray_address:
        import ray  # optional extra: pip install -r requirements-ray.txt
        ray.init(address=ray_address, ignore_reinit_error=True)
        remote = ray.remote(num_cpus=1)(run_one)
        fresh = ray.get([remote.remote(job) for job in todo])
    else:
        with ProcessPoolExecutor(min(workers, len(todo)), mp_context=get_context("spawn")) as pool:
            fresh = list(pool.map(run_one, todo))
    fresh = iter(fresh)
    return [done[i] if i in done else next(fresh) for i in range(len(cfgs))]


def mean_std(values: list[float]) -> str:
    """Mean ± std across seeds; with one seed there is no spread to show."""
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{statistics.fmean(values):.2f} ± {statistics.pstdev(values):.2f}"


def table(envs: list[str], seeds: list[int], N: int, base: dict, workers: int, ray_address: str | None,
          results: Path) -> str:
    """Run the grid, write results/table1.md and one curve PNG per task; return the table."""
    base_cfg = gspd.Config(**base)
    grid = [(env, name, gspd.Config(**{**asdict(base_cfg), "env": env, "seed": seed, "algo": None,
                                       "agent_opt": AGENT_OPT[gspd.Config(env=env).algo], **over}))
            for env in envs for name, over in settings(N, base_cfg.horizon).items() for seed in seeds]
    summaries = run_all([cfg for *_, cfg in grid], workers, ray_address)
    lines = ["| Environment | Algorithm | Return | Safety | Return, across seeds | Safety, across seeds | seeds | wall time / run |",
             "|---|---|---|---|---|---|---|---|"]
    for env in envs:
        for name in settings(N, base_cfg.horizon):
            runs = [s for (e, n, _), s in zip(grid, summaries) if e == env and n == name]
            # The paper's figure: mean ± std over the last 100 running averages (seed-averaged here).
            ret = f"{statistics.fmean(s['return_mean'] for s in runs):.2f} ± {statistics.fmean(s['return_std'] for s in runs):.2f}"
            saf = f"{statistics.fmean(s['safety_mean'] for s in runs):.2f} ± {statistics.fmean(s['safety_std'] for s in runs):.2f}"
            lines.append(f"| {env} | {name} | {ret} | {saf} | {mean_std([s['return_mean'] for s in runs])} | "
                         f"{mean_std([s['safety_mean'] for s in runs])} | {len(runs)} | "
                         f"{statistics.fmean(s['wall_time_s'] for s in runs):.0f} s |")
    text = "\n".join(lines) + "\n"
    results.mkdir(parents=True, exist_ok=True)
    (results / "table1.md").write_text(text)
    for env in envs:
        plot_runs([Path(s["run_dir"]) for (e, *_), s in zip(grid, summaries) if e == env], results / f"{env}.png")
    return text


def pyplot():
    """matplotlib's pyplot, headless; imported only when a grid is drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def setting_name(cfg: gspd.Config) -> str:
    """The name Table 1 gives a run's setting."""
    if cfg.unconstrained:
        return "Unconstrained"
    return "CSRL" if cfg.N == 0 else "PSRL" if cfg.N == cfg.horizon - 1 else f"GSRL-{cfg.N}"


def group_runs(run_dirs: list[Path]) -> list[tuple[str, list[tuple[gspd.Config, list[dict], Path]]]]:
    """Run folders as settings: runs that differ only in seed are one. Each setting comes with a label
    naming it, what else tells it apart from the others, and its seed count; in order of first appearance."""
    groups: dict[tuple, list] = {}
    for d in dict.fromkeys(run_dirs):
        cfg = gspd.load_config(d)
        key = tuple(sorted((k, str(v)) for k, v in asdict(cfg).items() if k not in ("seed", "out", "live", "vector")))
        groups.setdefault(key, []).append((cfg, gspd.read_csv(d / "progress.csv"), d))
    varying = {k for k, *_ in set().union(*groups) if len({dict(key)[k] for key in groups}) > 1}
    labelled = []
    for members in groups.values():
        cfg, seeds = members[0][0], len({c.seed for c, *_ in members})
        label = ", ".join([cfg.env] * ("env" in varying) + [setting_name(cfg)]
                          + [f"{k}={getattr(cfg, k)}" for k in sorted(varying - {"env", "N", "unconstrained"})]
                          + [f"{seeds} seed{'s' * (seeds > 1)}"])
        labelled.append((label, members))
    return labelled


def plot_runs(run_dirs: list[Path], path: Path) -> list[str]:
    """Figures 2-3 for any run folders: running-average return and safety, and λ, against episodes.

    Runs that differ only in seed are one setting (`group_runs`): a line for their mean and a band from
    their min to their max, so one bad seed shows as a band, not as a plateau no run had. The format
    follows `path`'s extension (png, svg, pdf). Returns the labels, in the legend's order.
    """
    import numpy as np
    groups = group_runs(run_dirs)
    envs = {cfg.env for _, members in groups for cfg, *_ in members}
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.6))
    for label, members in groups:
        n = min(len(rows) for _, rows, _ in members)
        episode = np.arange(1, n + 1)
        for ax, key in zip(axes, ("avg_return", "avg_safety", "lam")):
            values = np.array([[row[key] for row in rows[:n]] for _, rows, _ in members])
            line, = ax.plot(episode, values.mean(axis=0), lw=1.2, label=label)
            if len(members) > 1:
                ax.fill_between(episode, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.2, lw=0)
    where = f"{envs.pop()}: " if len(envs) == 1 else ""
    for ax, title in zip(axes, ("running-average return", "running-average safety", "λ")):
        ax.set(title=where + title, xlabel="episode")
        ax.grid(alpha=0.3)
    axes[1].set_ylim(-0.03, 1.03)
    for delta in sorted({cfg.delta for _, members in groups for cfg, *_ in members}):
        axes[1].axhline(1 - delta, color="grey", ls=":", lw=1, label=f"1 − δ = {1 - delta:.2f}")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [label for label, _ in groups]


def seeds_table(run_dirs: list[Path]) -> str:
    """Every seed of every setting, then the mean ± std across seeds: Table 1's statistic (mean of the
    last 100 running averages) of return and safety, and, where `eval` has run, the evaluated policy's
    safe rate and its 95 % lower bound (on a Reach task, and goals per episode). The last column counts the seeds whose bound reaches 1 − δ."""
    lines = ["| setting | return per seed | return | safety per seed | safety | eval: safe rate (95 % lower bound) per seed | bound ≥ 1 − δ |",
             "|---|---|---|---|---|---|---|"]
    for label, members in group_runs(run_dirs):
        summaries = [gspd.summarize(rows) for _, rows, _ in members]
        evals = [json.loads((d / "eval.json").read_text()) for *_, d in members if (d / "eval.json").is_file()]
        per_seed = {key: " / ".join(f"{s[key]:.{digits}f}" for s in summaries)
                    for key, digits in (("return_mean", 1), ("safety_mean", 2))}
        ev = " / ".join(f"{e['safe_rate']:.3f} ({e['safe_rate_lower95']:.3f})" for e in evals) or "–"
        if evals and all("goals_per_episode" in e for e in evals):  # a Reach task
            ev += "; goals per episode " + " / ".join(f"{e['goals_per_episode']:.2f}" for e in evals)
        passed = f"{sum(e['safe_rate_lower95'] >= e['target'] for e in evals)} of {len(evals)}" if evals else "–"
        lines.append(f"| {label} | {per_seed['return_mean']} | {mean_std([s['return_mean'] for s in summaries])} | "
                     f"{per_seed['safety_mean']} | {mean_std([s['safety_mean'] for s in summaries])} | {ev} | {passed} |")
    return "\n".join(lines) + "\n"


def sweep(Ns: list[int], seeds: list[int], base: dict, workers: int, ray_address: str | None, results: Path) -> str:
    """GSRL-N for each N and seed: results/nsweep.md and nsweep.png (return, safety, gradient variance)."""
    import numpy as np
    base_cfg = gspd.Config(**base)
    keys = [(N, seed) for N in Ns for seed in seeds]
    cfgs = [gspd.Config(**{**asdict(base_cfg), "N": N, "seed": seed, "agent_opt": AGENT_OPT[base_cfg.algo]})
            for N, seed in keys]
    summaries = run_all(cfgs, workers, ray_address)
    stats = {}  # N -> per seed: return, safety, and over the run's updates: the median relative and absolute
    for (N, _), s in zip(keys, summaries):  # variance, and the share of batches whose g was not all zero
        updates = gspd.read_csv(Path(s["run_dir"]) / "updates.csv")
        with_signal = [u for u in updates if u.get("g_grad_norm", 0) > 0]
        rel = float(np.median([u["g_grad_rel_var"] for u in with_signal])) if with_signal else np.nan
        var = float(np.median([u["g_grad_var"] for u in with_signal])) if with_signal else np.nan
        stats.setdefault(N, []).append((s["return_mean"], s["safety_mean"], rel, var, len(with_signal) / len(updates)))
    label = {N: "T" if N == base_cfg.horizon - 1 else str(N) for N in Ns}
    lines = [f"N sweep on {base_cfg.env}, GSRL-N, {len(seeds)} seed(s); mean ± std across seeds. Gradient variance:",
             "median over the run's PPO updates of the per-episode REINFORCE estimate of ∇V_g at the behaviour policy,",
             "over the batches where some g_t was 1 (elsewhere the estimate is exactly 0: no signal at all).", "",
             "| N | Return | Safety | relative variance tr Cov / ‖mean‖² | variance tr Cov | batches with signal |",
             "|---|---|---|---|---|---|"]
    for N in Ns:
        cols = [[v for v in c if v == v] for c in zip(*stats[N])]  # v == v drops NaN (no signal in a run)
        lines.append(f"| {label[N]} | " + " | ".join(mean_std(c) if c else "no signal" for c in cols) + " |")
    text = "\n".join(lines) + "\n"
    results.mkdir(parents=True, exist_ok=True)
    (results / "nsweep.md").write_text(text)

    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.6))
    titles = ("final return", "final safety", "∇V_g estimate: relative variance", "batches with any g_t = 1")
    for k, (ax, title) in zip((0, 1, 2, 4), zip(axes, titles)):  # stats columns plotted (3, the absolute variance, is not)
        means = [np.nanmean([row[k] for row in stats[N]]) for N in Ns]
        stds = [np.nanstd([row[k] for row in stats[N]]) for N in Ns]
        ax.errorbar(Ns, means, yerr=stds, marker="o", capsize=3)
        ax.set(title=f"{base_cfg.env}: {title}", xlabel="N", xscale="symlog")
        ax.set_xticks(Ns, [label[N] for N in Ns])
        ax.grid(alpha=0.3)
    axes[2].set_yscale("log")
    fig.tight_layout()
    fig.savefig(results / "nsweep.png", dpi=110)
    plt.close(fig)
    return text
