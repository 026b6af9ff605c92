"""gspd — Generalized Safe Primal-Dual (Algorithm 1 of "Generalized Constraint for Probabilistic Safe RL").

An episode has T steps, t = 0..T-1 (the paper writes t = 0..T; we count steps, so its T is our T-1).
  safety indicator   s_t = 1(cost_t == 0)
  window product     g_t = prod_{u=t-N}^{t} s_u  for t >= N (N+1 indicators), g_t = 0 for t < N   (eq. 5)
  episode safety     S   = prod_{t=0}^{T-1} s_t                                                    (eq. 2)
  policy step        any RL algorithm maximises  r_t + lam * g_t                          (Alg. 1, lines 3-8)
  dual step          lam <- max(0, lam - eta_lam * (S - (1 - delta)))                     (Alg. 1, line 10)
so lam rises after an unsafe episode (S = 0) and falls after a safe one: it settles where P(S = 1) = 1 - delta.
This is the default dual (--dual sgd); --dual pid adds a P and a D term to it (`Dual`).
lam is counted in units of the reward's scale u = (1 - gamma) * sigma_G (sigma_G: the running std of the discounted
returns, tracked by the agent): the agent maximises r_t + w * g_t with w = lam * u (agents.lagrangian_weight), so one
eta_lam serves tasks whose rewards differ 100-fold (docs/learner.md). --agent-opt lam_in_reward_units=0 gives the
literal r_t + lam * g_t.
N = 0 is the cumulative CMDP constraint (CSRL, eq. 4); N = T-1 makes g_{T-1} = S the only non-zero term
(PSRL, eq. 2); lam fixed at 0 is unconstrained RL. Theorem 2: if sum_t E[g_t] >= T - N - delta then
P(S = 1) >= 1 - delta. --dual-on count steps lam on that constraint itself, the episode's lost windows
V = T - N - sum_t g_t against a budget d: lam <- max(0, lam + eta_c * (V - d)); with N = 0, V is the episode's
cost and this is the CMDP of eq. (4) as PPO-Lagrangian solves it (`Dual`; docs/conventions.md).

Episodes run in lockstep batches of --num-envs (every task ends only at its horizon), all with the lam of
the batch's start; after the batch, one dual step per finished episode, in order. The envs step in this
process or in worker processes (--vector), with bit-identical results. The run folder's files are in runfolder.py,
the divergence guard in divergence.py, the live view and the GIFs in watch.py, the options in config.py, and records
with the table and curves of `plot` in records.py; the grids (table, frontier, sweep) are experiments.py's. Usage:
  python gspd.py --env ball-run --N 5            train (live table; Ctrl-C stops cleanly, --resume continues)
  python gspd.py eval runs/ball-run-N5-ppo-s0    evaluate the saved policy, with a Clopper-Pearson bound
      ... --gif ball-run.gif                     and watch its first evaluation episode
  python gspd.py plot runs/ball-run-N*-ppo-s*    curves of any runs; seeds of one setting as a band
"""
from __future__ import annotations

import json
import math
import os
import shlex
import sys
import time
from collections import deque
from dataclasses import asdict
from functools import partial
from pathlib import Path

import click
import numpy as np
import torch
from click.core import ParameterSource

import envs
import runfolder
from agents import PPO, TD3
from config import DUAL_ONLY, PID_ONLY, Config, config_options, flag, load_config, make_config
from divergence import Diverged, DivergenceGuard, suspects
from records import LAST, from_folder, plot_runs, read_record, seeds_table, summarize
from watch import Film, Reporter

ASYNC_WINS = ("car-run", "car-circle")  # where --vector async beat sync in training, every bench run (docs/speed.md)


# ---------------------------------------------------------------------------------------------- the math

def safety_window(safe, N: int) -> np.ndarray:
    """Window products of eq. (5): g_t = prod_{u=t-N}^{t} s_u for t >= N, and g_t = 0 for t < N.

    `safe` holds s_0..s_{T-1}. N = 0 returns s itself (CSRL, eq. 4); N = T-1 returns zeros except
    g_{T-1} = S, the episode's safety (PSRL, eq. 2). N > T-1 leaves no term and is an error.
    """
    s = np.asarray(safe, dtype=bool)
    if not 0 <= N <= len(s) - 1:
        raise ValueError(f"N must be in 0..{len(s) - 1} for an episode of {len(s)} steps; got {N}")
    g = np.zeros(len(s))
    g[N:] = np.lib.stride_tricks.sliding_window_view(s, N + 1).all(axis=1)
    return g


def window_step(safe_run: np.ndarray, s: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """One step of `safety_window` for a batch of episodes, as the rollout needs it.

    `safe_run` counts the consecutive safe steps up to t-1; g_t = 1 exactly when the last N+1
    indicators, s_{t-N}..s_t, are all 1, i.e. when the run including step t exceeds N (this also
    gives g_t = 0 for t < N, since the run is at most t+1).
    """
    safe_run = np.where(s, safe_run + 1, 0)
    return safe_run, (safe_run > N).astype(np.float32)


def dual_step(lam: float, error: float, lr: float, lam_max: float | None = None) -> float:
    """One projected dual step, lam <- [lam + lr * error]_+, optionally capped at lam_max. `error` is the episode's
    violation of the constraint (> 0: violated). Algorithm 1, line 10, is error = (1 - delta) - S."""
    lam = max(0.0, lam + lr * error)
    return lam if lam_max is None else min(lam, lam_max)


class Dual:
    """The dual variable lam, stepped once per finished episode (Algorithm 1, lines 9-10), from the episode's error
    e (> 0: the constraint is violated):
      --dual-on episode:  e = (1 - delta) - S,  S the episode's safety                             (Algorithm 1)
      --dual-on count:    e = V - d,  V = (T - N) - sum_t g_t the window terms that are 0, d = --budget (problem 5;
                          with N = 0, V is the episode's cost C: the CMDP of eq. (4) as PPO-Lagrangian steps it)
    sgd (the default): lam <- [lam + eta * e]_+ (`dual_step`), Algorithm 1's line 10 on S.
    pid (on S only): Stooke, Achiam & Abbeel's PID Lagrangian (2020), with S_avg a running average of S:
        I     <- [I + eta * e]_+                     the sgd step, as the integral term
        S_avg <- a * S_avg + (1 - a) * S             (starts at 1 - delta, where the error is 0)
        lam   =  [I + Kp * e(S_avg) + Kd * max(0, e(S_avg) - e(S_avg before))]_+
    With Kp = Kd = 0 it is the sgd step bit for bit. Every dual is capped at --lam-max when one is given, and makes
    no step in the first --lam-warmup episodes (0 by default). The choices, and the runs that chose eta and the
    gains: docs/conventions.md, docs/learner.md.
    """

    def __init__(self, cfg: Config):
        self.cfg, self.integral = cfg, cfg.lam0
        self.avg = 1.0 - cfg.delta  # S_avg starts with no error
        self.lam = 0.0 if cfg.unconstrained else cfg.lam0
        self.terms = (self.integral, 0.0, 0.0)  # the PID's I, P and D after the last step (P = D = 0 under sgd)
        self.episodes = 0  # episodes seen, for the warm-up

    def error(self, S: float, g_sum: float) -> float:
        cfg = self.cfg
        if cfg.dual_on == "count":
            return (cfg.horizon - cfg.N) - g_sum - cfg.budget
        return (1.0 - cfg.delta) - S

    def step(self, S: float, g_sum: float) -> float:
        """One episode's step, from its safety S and its sum_t g_t."""
        cfg, self.episodes = self.cfg, self.episodes + 1
        if cfg.unconstrained or self.episodes <= cfg.lam_warmup:  # lam stays: plain RL, or the warm-up
            return self.lam
        self.integral = dual_step(self.integral, self.error(S, g_sum), cfg.lam_lr, cfg.lam_max)
        if cfg.dual == "pid":
            before, self.avg = self.avg, cfg.pid_avg * self.avg + (1.0 - cfg.pid_avg) * S
            self.terms = (self.integral, cfg.pid_kp * (1.0 - cfg.delta - self.avg), cfg.pid_kd * max(0.0, before - self.avg))
        else:
            self.terms = (self.integral, 0.0, 0.0)
        self.lam = min(max(0.0, sum(self.terms)), math.inf if cfg.lam_max is None else cfg.lam_max)
        return self.lam

    def state_dict(self) -> dict:
        return {"integral": self.integral, "avg": self.avg, "lam": self.lam, "terms": list(self.terms), "episodes": self.episodes}

    def load_state_dict(self, d: dict) -> None:
        self.integral, self.lam, self.avg, self.terms = d["integral"], d["lam"], d["avg"], tuple(d["terms"])
        self.episodes = d.get("episodes", 0)  # checkpoints before --lam-warmup made no warm-up


def clopper_pearson_lower(k: int, n: int, alpha: float = 0.05) -> float:
    """One-sided exact (Clopper-Pearson) 1-alpha lower confidence bound on p from k successes in n trials.

    It is the p at which P(Binomial(n, p) >= k) = alpha, found by bisection (the tail grows with p).
    """
    if k == 0:
        return 0.0

    def tail(p):  # P(X >= k), summed in log space so large n stays exact enough
        return sum(math.exp(math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1)
                            + i * math.log(p) + (n - i) * math.log1p(-p)) for i in range(k, n + 1))
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if tail(mid) > alpha else (mid, hi)
    return lo


def episode_seed(seed: int, purpose: int, episode: int) -> int:
    """Start-state seed of one episode: a pure function of (run seed, purpose, index), so resume is exact.

    purpose 0 is training, 1 is evaluation: evaluation never replays a training start.
    """
    return int(np.random.SeedSequence([seed, purpose, episode]).generate_state(1)[0])


def statistic(episodes: int, window: int, last: int = LAST) -> str:
    """What `summarize` averages over a run of `episodes`, in words: a shorter run has fewer running averages, and
    those of its first episodes are over fewer episodes than the window."""
    n = min(last, episodes)
    lo, hi = min(episodes - n + 1, window), min(episodes, window)
    return f"the last {n} running averages over {hi if lo == hi else f'{lo} to {hi}'} episode{'s' * (hi > 1)}"


# ---------------------------------------------------------------------------------------------- the loop

def make_agent(cfg: Config, obs_dim: int, act_dim: int):
    return (PPO if cfg.algo == "ppo" else TD3)(obs_dim, act_dim, cfg.num_envs, cfg.agent_config(), seed=cfg.seed)


def make_envs(cfg: Config, n: int, render: int = 0) -> envs.Lockstep:
    """n envs of the run's task, split over one process per core (at least two) or all in this one, as
    --vector says; auto needs a second core. The first `render` envs render, and then all stay in this
    process, where eval --gif films them."""
    cores = os.cpu_count() or 1
    split = cfg.vector == "async" or (cfg.vector == "auto" and cfg.env in ASYNC_WINS and cores > 1)
    processes = max(2, cores) if split and not render else 1
    return envs.Lockstep([partial(envs.make, cfg.env, horizon=cfg.horizon, render_mode="rgb_array" if i < render else None)
                          for i in range(n)], processes)


def rollout(vec: envs.Lockstep, agent, seeds: list[int], deterministic: bool, N: int, learn=None, guard=None, on_step=None):
    """Run one lockstep batch of episodes, one per seed on the first len(seeds) envs of `vec`; return
    per-episode (return, cost, S, sum_t g_t) and the stats of the agent's updates. With `learn = lam`,
    transitions go to the agent (reward and g apart), it updates when ready, and `guard` (a
    DivergenceGuard) checks every action, every update and, at the end, the parameters. `on_step(t, r, c)`
    is called after every step t = 1..T (eval counts goals and films there).

    Line 3's Lagrangian reward L_t = r_t + w * g_t is formed in the agent's update, from the critics of r and g:
    w = agents.lagrangian_weight(lam, gamma, sigma_G, ...) = lam * u, lam in units of the reward's scale
    u = (1 - gamma) * sigma_G (or w = lam, the paper's literal L_t, with lam_in_reward_units=0).
    """
    obs = vec.reset(seeds)
    n = len(seeds)
    ret, cost, g_sum, safe_run = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
    S, updates, t = np.ones(n, dtype=bool), [], 0
    while True:
        action = agent.act(obs, deterministic=deterministic)
        t += 1
        if learn is not None:
            guard.check_action(action, t)
        next_obs, r, terminated, truncated, c = vec.step(action)
        s = c == 0                                        # s_t = 1(cost_t == 0)
        safe_run, g = window_step(safe_run, s, N)         # g_t, eq. (5)
        S &= s                                            # S = prod_t s_t (line 9)
        ret, cost, g_sum = ret + r, cost + c, g_sum + g
        if on_step is not None:
            on_step(t, r, c)
        if learn is not None:
            agent.store(obs, action, r, g, terminated, truncated, next_obs)   # line 4: r and g kept apart
            if agent.ready():
                updates.append(agent.update(learn))       # lines 3, 6-8: primal step on L_t = r_t + w * g_t
                guard.check_update(updates[-1])
        obs = next_obs
        if (terminated | truncated).all():                # lockstep: every task ends only at the horizon
            if learn is not None:
                guard.check_parameters()
            return ret, cost, S, g_sum, updates


def train(cfg: Config, run_dir: Path | None = None, resume: bool = False, on_batch=None,
          machines: list | None = None) -> list[dict]:
    """Algorithm 1. Returns one row per episode; with `run_dir`, also keeps the run's files (`runfolder.Bookkeeping`),
    its checkpoints naming the machines that trained it, which `machines`, a list, receives for summary.json.

    Exactly cfg.episodes episodes run. If that is not a multiple of num_envs, the last batch runs only the episodes
    left: rows and dual steps like any other, but the agent acts in them without learning from them, since it takes
    transitions of all num_envs envs at once. Ctrl-C ends the current batch, then saves; a second Ctrl-C aborts at
    once. A non-finite action, loss or parameter raises Diverged, saving nothing: the last checkpoint stays good.
    """
    torch.set_num_threads(1)  # seeds: networks and exploration by the agent's own generators, starts by episode_seed
    with (make_envs(cfg, cfg.num_envs) as vec, runfolder.stop_on_sigint() as stop,
          runfolder.Bookkeeping(run_dir, resume, [] if machines is None else machines) as files):
        agent = make_agent(cfg, vec.observation_space.shape[0], vec.action_space.shape[0])
        dual = Dual(cfg)                                                  # lambda^0 = --lam0
        rows = files.restore(agent, dual)  # none for a new run; on resume, the rows up to its checkpoint
        guard, recent = DivergenceGuard(agent, files.update_rows), deque(rows[-cfg.window:], maxlen=cfg.window)
        (steps, elapsed0), t0 = (rows[-1]["steps"], rows[-1]["time"]) if rows else (0, 0.0), time.perf_counter()
        while len(rows) < cfg.episodes and not stop["now"]:              # line 1: for k = 0, 1, ...
            k, n = len(rows), min(cfg.num_envs, cfg.episodes - len(rows))  # the last batch: the episodes left
            lam_k = dual.lam                                              # lines 2-8 with lam^k frozen: `rollout`
            try:
                ret, cost, S, g_sum, updates = rollout(vec, agent, [episode_seed(cfg.seed, 0, k + i) for i in range(n)],
                                                       False, cfg.N, lam_k if n == cfg.num_envs else None, guard)
            except Diverged as e:
                raise Diverged(f"Training diverged in episodes {k + 1}-{k + n}: {e}. "
                               f"Most likely at fault: {suspects(cfg, lam_k)}.") from None
            except envs.WorkerError as e:
                raise envs.WorkerError(f"In episodes {k + 1}-{k + n}, {e}") from None
            for i in range(n):
                rows.append(episode_row(recent, elapsed0 + time.perf_counter() - t0, episode=k + i + 1,
                                        steps=steps + (i + 1) * cfg.horizon, **{"return": float(ret[i])},
                                        cost=float(cost[i]), safe=int(S[i]), g_sum=float(g_sum[i]), lam=lam_k))
                dual.step(float(S[i]), float(g_sum[i]))                   # lines 9-10: S, then the dual step
            steps += n * cfg.horizon
            files.batch(rows, n, updates, agent, dual)  # the batch's rows and updates; a checkpoint every 500 episodes
            if on_batch:
                on_batch(rows)
        files.finish(agent, dual, len(rows))  # not on an abort: mid-batch state is not a place to resume from
        return rows


def episode_row(recent: deque, elapsed: float, **row) -> dict:
    """An episode's row of progress.csv: its own numbers, then the running averages over `recent`, which it joins."""
    recent.append(row)
    row.update(avg_return=float(np.mean([q["return"] for q in recent])), avg_safety=float(np.mean([q["safe"] for q in recent])),
               avg_cost=float(np.mean([q["cost"] for q in recent])), time=elapsed)
    return row


def launch(cfg: Config, run_dir: Path, resume: bool = False, on_batch=None) -> dict | None:
    """Train into a run folder, new or resumed, that the caller holds (`runfolder.hold`); at the end write
    summary.json and return it (None if stopped)."""
    if not resume:
        # the agent's hyper-parameters as resolved now, so a default changed later does not change what the run was
        (run_dir / "config.json").write_text(json.dumps({**asdict(cfg), "agent": asdict(cfg.agent_config())}, indent=2))
    machines = []
    rows = train(cfg, run_dir, resume=resume, on_batch=on_batch, machines=machines)
    if len(rows) < cfg.episodes:
        return None
    summary = {**summarize(rows), "episodes": len(rows), "steps": rows[-1]["steps"], "wall_time_s": rows[-1]["time"],
               "machines": machines,  # and the dual's final state (the PID's I, P and D: the share of λ each carries)
               "dual": torch.load(run_dir / "checkpoint.pt", weights_only=False)["dual"]}
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


# ---------------------------------------------------------------------------------------------- the evaluation

def evaluate(cfg: Config, run_dir: Path, episodes: int, film: Film | None = None, film_stochastic: bool = False) -> dict:
    """Run the saved policy on fresh start states, deterministically and as it was trained; exact bounds on
    P(episode safe) for each.

    The deterministic policy acts by its mean action (TD3: without exploration noise). The stochastic one samples
    its actions as in training, from noise seeded by the run's seed (purpose 2 of `episode_seed`), so it is
    reproducible; the paper's training statistic measures this policy. Both play the same start states, so they
    differ only by the noise. The result is the deterministic one's, with the stochastic one's under "stochastic".
    On a Reach task it also counts the goals reached: the steps that pay more than half of envs.GOAL_BONUS.
    With a `film` (of the stochastic evaluation if `film_stochastic`), the envs of its episodes render too, all in
    this process: the visual-only markers leave the physics bit-identical, and filming inside the batch keeps the
    policy's batched arithmetic, so the film shows exactly the episodes evaluated.
    """
    torch.set_num_threads(1)
    with make_envs(cfg, min(cfg.num_envs, episodes), render=film.episodes if film else 0) as vec:
        agent = make_agent(cfg, vec.observation_space.shape[0], vec.action_space.shape[0])
        runfolder.load_checkpoint(run_dir, agent)
        lam = runfolder.read_csv(run_dir / "progress.csv")[-1]["lam"] if film else None  # the final λ: the last batch's
        results = {}
        for stochastic in (False, True):
            if stochastic:
                agent.seed_noise(episode_seed(cfg.seed, 2, 0))
            rets, costs, safes, goals = [], [], [], []
            for k in range(0, episodes, cfg.num_envs):
                n = min(cfg.num_envs, episodes - k)  # the last batch runs only the episodes left
                filming = film.batch(vec.envs[:n], k, lam) if film and stochastic == film_stochastic else None
                batch_goals = np.zeros(n, dtype=int)

                def on_step(t, r, c):
                    batch_goals[:] += r > envs.GOAL_BONUS / 2
                    if filming is not None:
                        filming(t, r, c)
                ret, cost, S, _, _ = rollout(vec, agent, [episode_seed(cfg.seed, 1, k + i) for i in range(n)],
                                             not stochastic, cfg.N, on_step=on_step)
                rets += list(ret); costs += list(cost); safes += list(S); goals += list(batch_goals)
            k_safe = int(np.sum(safes))
            res = {"episodes": episodes, "return_mean": float(np.mean(rets)), "cost_mean": float(np.mean(costs)),
                   "safe_rate": k_safe / episodes, "safe_rate_lower95": clopper_pearson_lower(k_safe, episodes),
                   "target": 1 - cfg.delta}
            if cfg.env.endswith("-reach"):
                res |= {"goals_per_episode": float(np.mean(goals)), "episodes_with_goal": float(np.mean(np.array(goals) > 0))}
            results[stochastic] = res
    return {**results[False], "stochastic": results[True]}


# ---------------------------------------------------------------------------------------------- the CLI of one run: train, eval, plot

def command() -> str:
    """How gspd was run, for the hints that say what to run next: the interpreter as sys.executable names it, relative
    to the current folder when inside it (.venv/bin/python, not a python that may lack the packages), and gspd.py by
    the path used."""
    python = Path(sys.executable)
    python = str(python.relative_to(Path.cwd())) if python.is_relative_to(Path.cwd()) else sys.executable
    if os.sep not in python:  # a bare name would be looked up on PATH
        python = os.path.join(".", python)
    return shlex.join([python, sys.argv[0] if sys.argv[0].endswith("gspd.py") else "gspd.py"])


@click.group(invoke_without_command=True, context_settings={"help_option_names": ["-h", "--help"]})
@config_options
@click.option("--resume", "resume", type=click.Path(file_okay=False, path_type=Path),
              help="Continue the run in this folder to its configured number of episodes (other options are ignored).")
@click.pass_context
def cli(ctx, resume, **options):
    """Train a policy whose whole trajectory is safe with probability >= 1 - delta (GSPD, Algorithm 1).

    Example: python gspd.py --env ball-run --N 5   (GSRL-5; --N 0 is CSRL, --N T is PSRL,
    --unconstrained is plain RL). The run folder keeps config.json, progress.csv (one row per episode),
    checkpoint.pt and summary.json.
    """
    if ctx.invoked_subcommand is not None:
        return
    if resume:
        if missing := run_files_missing(resume):
            raise click.BadParameter(f"{resume} is not a gspd run folder (no {missing})", param_hint="--resume")
        cfg, run_dir = load_config(resume), resume
    else:
        given = [flag(name) for name in DUAL_ONLY if ctx.get_parameter_source(name) != ParameterSource.DEFAULT]
        if options["unconstrained"] and given:
            raise click.UsageError(f"--unconstrained makes no dual steps, so {', '.join(given)} would do nothing: "
                                   f"drop {'it' if len(given) == 1 else 'them'}, or --unconstrained")
        pid = [flag(name) for name in PID_ONLY if ctx.get_parameter_source(name) != ParameterSource.DEFAULT]
        if options["dual"] != "pid" and pid:
            raise click.UsageError(f"{', '.join(pid)} {'is' if len(pid) == 1 else 'are'} read only by --dual pid: "
                                   f"drop {'it' if len(pid) == 1 else 'them'}, or add --dual pid")
        cfg = make_config(**options)
        run_dir = Path(cfg.out) / cfg.name
    try:
        with runfolder.hold(run_dir):
            if not resume and any(p.name != runfolder.LOCK for p in run_dir.iterdir()):
                raise click.UsageError(f"{run_dir} exists already: continue it with --resume {run_dir}, "
                                       "or pick another --seed or --out")
            with Reporter(cfg, live=cfg.live and sys.stdout.isatty()) as report:
                summary = launch(cfg, run_dir, resume=bool(resume), on_batch=report)
    except Diverged as e:  # exit code 1, one message
        if (run_dir / "checkpoint.pt").is_file():
            where = (f"The last checkpoint, from before this, is intact: {command()} --resume {run_dir} continues "
                     "from it with the same settings (so it would diverge here again); for other settings, start a "
                     "new run with another --out.")
        else:
            where = (f"No checkpoint was saved before this (the first comes at episode {runfolder.CHECKPOINT_EVERY}): remove "
                     f"{run_dir}, or pick another --out, to start again with other settings.")
        raise click.ClickException(f"{e}\n{where}")
    except envs.WorkerError as e:  # exit code 1, one message, and no worker left waiting
        raise click.ClickException(f"{e}\nThe rows of the batches before, and the last checkpoint if any, are saved in {run_dir}.")
    if summary is None:
        click.echo(f"Stopped; progress and checkpoint are saved.\nResume with: {command()} --resume {run_dir}")
        return
    click.echo(f"{cfg.name}: return {summary['return_mean']:.2f} ± {summary['return_std']:.2f}, "
               f"safety {summary['safety_mean']:.2f} ± {summary['safety_std']:.2f} "
               f"(mean ± std of {statistic(summary['episodes'], cfg.window)}); "
               f"{summary['wall_time_s']:.0f} s. Saved in {run_dir}")


def run_files_missing(run_dir: Path) -> str:
    """Which of a run folder's config.json and checkpoint.pt are missing, in words ("" if neither)."""
    return " and ".join(name for name in ("config.json", "checkpoint.pt") if not (run_dir / name).is_file())


def check_output(path: Path, suffixes: tuple[str, ...], hint: str) -> None:
    """Exit 2 before any work unless `path` ends in one of `suffixes` and can be written."""
    if path.suffix.lower() not in suffixes:
        raise click.BadParameter(f"{path} must end in {' or '.join(suffixes)}", param_hint=hint)
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise click.BadParameter(f"cannot write {path}: its folder must exist and be writable", param_hint=hint)


@cli.command("eval")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--episodes", type=click.IntRange(min=1), default=200, show_default=True,
              help="Evaluation episodes, each from a fresh start state the training never saw.")
@click.option("--gif", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the evaluation's first episodes as an animated GIF to this file (*.gif).")
@click.option("--gif-episodes", type=click.IntRange(min=1), default=1, show_default=True,
              help="Episodes in the GIF, at most --episodes.")
@click.option("--stochastic", is_flag=True, help="Film the stochastic evaluation for --gif instead of the deterministic one.")
def eval_cmd(run_dir, episodes, gif, gif_episodes, stochastic):
    """Run a saved policy twice, by its mean action and sampling its actions as in training, and bound each one's
    probability of a safe episode.

    The stochastic policy is the one that was trained, and the one the training's safety measures; the
    deterministic one is what a deployment would usually run. Both play the same fresh start states, and the
    noise is seeded by the run's seed, so eval gives the same numbers every time. The Clopper-Pearson 95% lower
    bound answers "is this policy (1 - delta)-safe?" honestly: the training's running averages mix many policies
    and carry no confidence. --gif shows the policy at work: every second step of its first episode(s), with a
    caption that turns red on unsafe steps.
    """
    if missing := run_files_missing(run_dir):
        raise click.BadParameter(f"no {missing} in {run_dir}", param_hint="RUN_DIR")
    if gif is not None:
        check_output(gif, (".gif",), "--gif")
        if gif_episodes > episodes:
            raise click.BadParameter(f"must be in 1..{episodes} (--episodes); got {gif_episodes}", param_hint="--gif-episodes")
    elif stochastic:
        raise click.BadParameter("picks the evaluation that --gif films; give --gif too", param_hint="--stochastic")
    cfg = load_config(run_dir)
    film = Film(cfg, gif_episodes) if gif else None
    try:
        res = evaluate(cfg, run_dir, episodes, film, film_stochastic=stochastic)
    except envs.WorkerError as e:
        raise click.ClickException(str(e))
    (run_dir / "eval.json").write_text(json.dumps(res, indent=2))
    for kind, r in (("deterministic", res), ("stochastic", res["stochastic"])):
        verdict = ("meets, with 95% confidence," if r["safe_rate_lower95"] >= r["target"] else
                   "falls short of" if r["safe_rate"] < r["target"] else "does not demonstrate")
        goals = (f", {r['goals_per_episode']:.2f} goals per episode ({r['episodes_with_goal']:.0%} of episodes reach one)"
                 if "goals_per_episode" in r else "")
        click.echo(f"{cfg.name}, {episodes} episodes, {kind}: return {r['return_mean']:.2f}, cost {r['cost_mean']:.2f}"
                   f"{goals}, safe {r['safe_rate']:.3f} (95% lower bound {r['safe_rate_lower95']:.3f}): "
                   f"{verdict} the target 1 - delta = {r['target']:.2f}")
    if film:
        frames = film.save(gif)
        click.echo(f"{gif}: the {'stochastic' if stochastic else 'deterministic'} episode(s) 1..{gif_episodes}, "
                   f"{frames} frames, {gif.stat().st_size / 1024:.0f} KB")


PLOT_FORMATS = (".png", ".svg", ".pdf")


@cli.command("plot")
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=Path("curves.png"),
              show_default=True, help=f"Figure file; the extension picks the format: {', '.join(PLOT_FORMATS)}.")
def plot_cmd(runs, output):
    """Running-average return and safety, and λ, against episodes for any run folders or grid records (*.json),
    with the 1 - delta line.

    Runs that differ only in seed are drawn as one line (their mean) with a band (their min to max),
    e.g. python gspd.py plot runs/ball-run-N0-ppo-s* runs/ball-run-N5-ppo-s* -o n0-n5.png. It also prints
    each setting's return and safety per seed and across seeds, with the eval results where eval ran.
    """
    for run in runs:
        is_folder = (run / "config.json").is_file() and (run / "progress.csv").is_file()
        if not is_folder and not (run.suffix == ".json" and read_record(run) is not None):
            raise click.BadParameter(f"{run} is neither a gspd run folder (config.json and progress.csv) nor a "
                                     "record (results/records/*.json)", param_hint="RUNS")
    check_output(output, PLOT_FORMATS, "-o")
    loaded = [read_record(r) if r.suffix == ".json" else from_folder(r) for r in dict.fromkeys(runs)]
    labels = plot_runs(loaded, output)
    click.echo(f"{output}: {'; '.join(labels)}\n")
    click.echo(seeds_table(loaded))


if __name__ == "__main__":
    cli()
