"""A run's configuration: every option of `gspd.py`, checked once (`Config`), as config.json saves it and the CLI
offers it (`config_options`, one Click option per field, so every default and help text exists once)."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import click

import envs
from agents import PPOConfig, TD3Config

ALGOS = ("ppo", "td3")
DUALS = ("sgd", "pid")
DUAL_ON = ("episode", "count")
VECTORS = ("sync", "async", "auto")
# eta by what the dual steps on, chosen on the tuning seeds (docs/learner.md): S's error lies in [-delta, 1 - delta]; the count's, V - d, is in
# window terms (the cost's units, as PPO-Lagrangian's step size is), and an episode can lose tens of them
LAM_LR = {"episode": 1.0, "count": 0.001}  # the study's steps 1 and 2 (docs/learner.md)
# the options that only steer the dual, refused with --unconstrained (--delta stays: it is eval's target too)
DUAL_ONLY = ("dual_on", "budget", "dual", "lam_lr", "lam0", "lam_max", "lam_warmup", "pid_kp", "pid_kd", "pid_avg")
BOOLS = {"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False}  # --agent-opt's spellings of a bool
PID_ONLY = ("pid_kp", "pid_kd", "pid_avg")  # the options only --dual pid reads


def flag(name: str) -> str:
    """The CLI option of a Config field, lam_lr's --lam-lr: what error messages name, since the CLI is the main user."""
    return "--" + name.replace("_", "-")


@dataclass(frozen=True)
class Config:
    # run
    env: str = field(default="ball-run", metadata={"help": "Task: Ball or Car agent x Run, Circle or Reach."})
    episodes: int = field(default=3000, metadata={"help": "Training episodes k (the paper: 3000); exact: the last batch may be narrower (docs/conventions.md)."})
    seed: int = field(default=0, metadata={"help": "Seed of networks, exploration and every episode's start state."})
    window: int = field(default=100, metadata={"help": "Episodes in the running averages of return and safety (the paper: 100)."})
    out: str = field(default="runs", metadata={"help": "Folder of the run folders, each named <env>-<setting>-<algo>-s<seed>, e.g. ball-run-N5-ppo-s0."})
    live: bool = field(default=True, metadata={"help": "Live table in a terminal; --no-live prints plain lines."})
    # env
    horizon: int = field(default=200, metadata={"help": "Episode length T in steps (the paper: 200)."})
    num_envs: int = field(default=8, metadata={"help": "Episodes rolled out side by side (batched inference)."})
    vector: str = field(default="auto", metadata={"help": "Where the envs step: sync here, async in a process per core, auto: async on car-run and car-circle; same rows."})
    # gspd
    N: int = field(default=5, metadata={"help": "Window of eq. (5): g_t is the product of the last N+1 safety indicators; 0 = CSRL, T = PSRL (horizon-1)."})
    unconstrained: bool = field(default=False, metadata={"help": "Keep lam at 0 and make no dual steps: plain RL, the paper's upper bound on return."})
    delta: float = field(default=0.05, metadata={"help": "Allowed failure probability: the target is P(episode safe) >= 1 - delta (the paper: 0.05)."})
    lam0: float = field(default=0.0, metadata={"help": "Initial dual variable lam^0 (the paper: 0)."})
    lam_lr: float | None = field(default=None, metadata={"help": "Dual step size eta (not in the paper; lam in reward units) [default: 1.0 on S, 0.001 on the count]."})
    lam_max: float | None = field(default=None, metadata={"help": "Optional cap on lam, so a run that cannot be made safe does not blow up [default: no cap]."})
    lam_warmup: int = field(default=0, metadata={"help": "First episodes with no dual step, lam held at --lam0 (a warm-up) [default: 0, as Algorithm 1]."})
    dual_on: str = field(default="episode", metadata={"help": "What the dual steps on: episode, its safety S (Algorithm 1); count, its window violations vs --budget."})
    budget: float | None = field(default=None, metadata={"help": "--dual-on count: allowed expected window violations per episode [default: delta, Theorem 2's threshold]."})
    dual: str = field(default="sgd", metadata={"help": "Dual: sgd, the paper's step (Alg. 1, line 10); pid, Stooke et al.'s PID Lagrangian around it (on S)."})
    pid_kp: float = field(default=50.0, metadata={"help": "PID dual: gain on the error (1 - delta) - S_avg."})
    pid_kd: float = field(default=100.0, metadata={"help": "PID dual: gain on the error's rise since the last episode."})
    pid_avg: float = field(default=0.95, metadata={"help": "PID dual: S_avg <- pid_avg * S_avg + (1 - pid_avg) * S, about 1/(1 - pid_avg) episodes."})
    # agent
    algo: str | None = field(default=None, metadata={"help": "RL-Algo of Algorithm 1 [default: ppo, td3 on car-reach, as in the paper]."})
    agent_opt: tuple[str, ...] = field(default=(), metadata={"help": "Agent hyper-parameter NAME=VALUE, repeatable, e.g. hidden=64: a field of PPOConfig or TD3Config."})

    def __post_init__(self):
        """Check every field once; the CLI turns these errors into exit code 2."""
        def need(ok, msg):
            if not ok:
                raise ValueError(msg)
        need(self.env in envs.ENV_NAMES, f"--env must be one of {', '.join(envs.ENV_NAMES)}; got {self.env!r}")
        need(self.algo in (None, *ALGOS), f"--algo must be one of {', '.join(ALGOS)}; got {self.algo!r}")
        need(self.dual in DUALS, f"--dual must be one of {', '.join(DUALS)}; got {self.dual!r}")
        need(self.vector in VECTORS, f"--vector must be one of {', '.join(VECTORS)}; got {self.vector!r}")
        for name in ("episodes", "horizon", "window", "num_envs"):
            need(getattr(self, name) >= 1, f"{flag(name)} must be >= 1; got {getattr(self, name)}")
        need(self.lam_warmup >= 0, f"--lam-warmup must be >= 0; got {self.lam_warmup}")
        need(0 <= self.N < self.horizon, f"--N must be in 0..{self.horizon - 1} (--horizon - 1, or the letter T); got {self.N}")
        need(0 < self.delta < 1, f"--delta must be in the open interval (0, 1); got {self.delta}")
        need(0 <= self.pid_avg < 1, f"--pid-avg must be in [0, 1); got {self.pid_avg}")
        need(self.lam_max is None or self.lam_max >= self.lam0, f"--lam-max must be >= --lam0 ({self.lam0}); got {self.lam_max}")
        need(self.dual_on in DUAL_ON, f"--dual-on must be one of {', '.join(DUAL_ON)}; got {self.dual_on!r}")
        need(self.dual != "pid" or self.dual_on == "episode", "--dual pid steps on S (--dual-on episode); the count's "
             "dual, the CMDP, is PPO-Lagrangian's step (--dual sgd)")
        if self.lam_lr is None:  # resolved once, so config.json records what ran
            object.__setattr__(self, "lam_lr", LAM_LR[self.dual_on])
        for name in ("lam0", "lam_lr", "pid_kp", "pid_kd"):
            need(getattr(self, name) >= 0, f"{flag(name)} must be >= 0; got {getattr(self, name)}")
        need(self.budget is None or self.dual_on == "count", "--budget is the threshold of --dual-on count; the "
             "episode dual's target is 1 - delta (--delta)")
        need(self.budget is None or 0 <= self.budget < self.horizon - self.N,
             f"--budget must be in [0, {self.horizon - self.N}) (T - N window terms); got {self.budget}")
        if self.dual_on == "count" and self.budget is None:  # Theorem 2's threshold, recorded in config.json
            object.__setattr__(self, "budget", self.delta)
        if self.algo is None:  # resolve the paper's default once, so config.json records what ran
            object.__setattr__(self, "algo", "td3" if self.env == "car-reach" else "ppo")
        object.__setattr__(self, "agent_opt", tuple(self.agent_opt))  # JSON gives a list back
        self.agent_config()

    def agent_config(self) -> PPOConfig | TD3Config:
        """The agent's hyper-parameters: its defaults, PPO's rollout set to one episode, then --agent-opt.

        PPO's learning rate decays linearly towards 0 over the run's updates (total_updates=0 keeps it constant).
        """
        kind = PPOConfig if self.algo == "ppo" else TD3Config
        types = {f.name: type(f.default) for f in fields(kind)}
        opts = {"rollout_steps": self.horizon} if kind is PPOConfig else {}  # updates fall on episode boundaries
        for opt in self.agent_opt:
            key, _, value = opt.partition("=")
            if key not in types:
                raise ValueError(f"--agent-opt {key!r} is not a {kind.__name__} field; valid: {', '.join(types)}")
            try:
                opts[key] = BOOLS[value.lower()] if types[key] is bool else types[key](value)
            except (KeyError, ValueError):
                takes = f"true or false ({', '.join(BOOLS)})" if types[key] is bool else \
                    f"{'an' if types[key] is int else 'a'} {types[key].__name__}"
                raise ValueError(f"--agent-opt {key}={value!r}: {key} takes {takes}") from None
        if kind is PPOConfig and "total_updates" not in opts:
            opts["total_updates"] = self.episodes // self.num_envs * self.horizon // opts["rollout_steps"]  # full batches
        cfg = kind(**opts)
        if kind is PPOConfig and cfg.rollout_steps * self.num_envs < 2 * cfg.num_minibatches:
            raise ValueError(f"a PPO minibatch needs 2 samples at least: rollout_steps x --num-envs = {cfg.rollout_steps} "
                             f"x {self.num_envs} is too few for {cfg.num_minibatches} minibatches (--agent-opt num_minibatches)")
        return cfg

    @property
    def name(self) -> str:
        """<env>-<setting>-<algo>-s<seed>; the setting names the PID dual, a count dual, a budget other than delta and
        a delta other than the paper's, so that the runs of a grid do not share a folder."""
        setting = "unconstrained" if self.unconstrained else f"N{self.N}" + "-pid" * (self.dual == "pid")
        if self.dual_on == "count":
            setting += "-count" + (f"-d{self.budget:g}" if self.budget != self.delta else "")
        if self.delta != Config.delta:
            setting += f"-delta{self.delta:g}"
        return f"{self.env}-{setting}-{self.algo}-s{self.seed}"


def config_from_json(saved: dict) -> Config:
    """A Config from what launch wrote to config.json. Where a default of the agent changed since the run started,
    the value recorded then is added to its agent_opt, so the run means what it meant (folders from before `agent`
    was recorded take today's defaults)."""
    recorded = saved.pop("agent", {})
    cfg = Config(**saved)
    today = asdict(cfg.agent_config())
    changed = tuple(f"{k}={v}" for k, v in recorded.items() if k not in today or today[k] != v)
    return replace(cfg, agent_opt=cfg.agent_opt + changed) if changed else cfg


def load_config(run_dir: Path) -> Config:
    """The run's Config (`config_from_json`). A config.json this version cannot take (e.g. an option since removed)
    is a usage error."""
    try:
        return config_from_json(json.loads((run_dir / "config.json").read_text()))
    except (TypeError, ValueError) as e:
        raise click.UsageError(f"{run_dir}/config.json does not fit this version of gspd ({e}); "
                               f"use the commit that made the run") from None


class NType(click.ParamType):
    """--N takes an integer or the letter T (the whole episode: horizon - 1)."""
    name = "INTEGER|T"

    def convert(self, value, param, ctx):
        if isinstance(value, int) or value == "T":
            return value
        try:
            return int(value)
        except ValueError:
            self.fail(f"{value!r} is neither an integer nor T", param, ctx)


def make_config(**options) -> Config:
    if options.get("N") == "T":
        options["N"] = options["horizon"] - 1
    try:
        return Config(**options)
    except ValueError as e:
        raise click.UsageError(str(e))


def config_options(func):
    """One Click option per Config field, so every default and help text exists once."""
    special = {"env": click.Choice(envs.ENV_NAMES), "algo": click.Choice(ALGOS), "dual": click.Choice(DUALS),
               "vector": click.Choice(VECTORS), "dual_on": click.Choice(DUAL_ON), "N": NType()}
    for f in reversed(fields(Config)):
        option = flag(f.name)
        if f.type.startswith("tuple"):
            func = click.option(option, f.name, multiple=True, metavar="NAME=VALUE", help=f.metadata["help"])(func)
        elif f.type == "bool":
            decl = f"{option}/--no-{f.name}" if f.default else option
            func = click.option(decl, f.name, is_flag=True, default=f.default, help=f.metadata["help"])(func)
        else:
            kind = special.get(f.name, {"int": int, "float": float, "str": str}.get(f.type.split(" ")[0], float))
            func = click.option(option, f.name, type=kind, default=f.default, help=f.metadata["help"],
                                show_default=f.default is not None)(func)
    return func
