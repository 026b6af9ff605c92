"""The math of gspd.py, by hand and by exact enumeration of every indicator sequence of a short episode.

Convention (as in gspd.py): an episode has T steps t = 0..T-1, so N ranges over 0..T-1 and eq. (5)'s sum
has T - N terms. Theorem 2's bound, eq. (8), then reads P(S = 1) >= 1 - (T - N) + sum_t E[g_t].
"""
import itertools
import math

import numpy as np
import pytest

from dataclasses import asdict, replace

from gspd import Config, Dual, clopper_pearson_lower, dual_step, safety_window, window_step

T = 7
SEQUENCES = np.array(list(itertools.product([0, 1], repeat=T)), dtype=bool)  # all 2^T indicator sequences


def iid(p):
    return np.prod(np.where(SEQUENCES, p, 1 - p), axis=1)


def sticky_markov(p0, p_fail, p_stay_failed):
    """s_0 safe w.p. p0; a safe step fails next w.p. p_fail; a failed step stays failed w.p. p_stay_failed."""
    prob = np.where(SEQUENCES[:, 0], p0, 1 - p0)
    for t in range(1, T):
        prev, cur = SEQUENCES[:, t - 1], SEQUENCES[:, t]
        p_safe = np.where(prev, 1 - p_fail, 1 - p_stay_failed)
        prob = prob * np.where(cur, p_safe, 1 - p_safe)
    return prob


DISTRIBUTIONS = {
    "iid 0.6": iid(0.6), "iid 0.9": iid(0.9), "iid 0.99": iid(0.99),
    "markov sticky": sticky_markov(0.95, 0.05, 0.8), "markov very sticky": sticky_markov(0.99, 0.01, 0.99),
}


G_SUMS = np.array([[safety_window(s, N).sum() for N in range(T)] for s in SEQUENCES])  # sum_t g_t per sequence, N


def expected_g_sum(prob, N):
    return prob @ G_SUMS[:, N]


def test_safety_window_by_hand():
    s = [1, 1, 0, 1, 1, 1]
    assert safety_window(s, 0).tolist() == [1, 1, 0, 1, 1, 1]            # CSRL: g_t = s_t
    assert safety_window(s, 1).tolist() == [0, 1, 0, 0, 1, 1]            # g_0 = 0: the sum starts at t = N
    assert safety_window(s, 2).tolist() == [0, 0, 0, 0, 0, 1]
    assert safety_window(s, 5).tolist() == [0, 0, 0, 0, 0, 0]            # PSRL: g_{T-1} = S = 0
    assert safety_window([1] * 6, 5).tolist() == [0, 0, 0, 0, 0, 1]      # PSRL: g_{T-1} = S = 1
    with pytest.raises(ValueError, match="0..5"):
        safety_window(s, 6)


def test_psrl_window_is_episode_safety_and_csrl_counts_safe_steps():
    for s in SEQUENCES:
        g = safety_window(s, T - 1)
        assert g[:-1].sum() == 0 and g[-1] == s.all()
        assert safety_window(s, 0).sum() == s.sum()


def test_streaming_window_matches_the_formula():
    """The rollout computes g_t step by step for a batch; it must equal eq. (5) for every N."""
    for N in range(T):
        run, g = np.zeros(len(SEQUENCES), dtype=np.int64), []
        for t in range(T):
            run, g_t = window_step(run, SEQUENCES[:, t], N)
            g.append(g_t)
        expected = np.array([safety_window(s, N) for s in SEQUENCES])
        np.testing.assert_array_equal(np.stack(g, axis=1), expected)


def test_dual_step_sign_projection_and_cap():
    step = lambda lam, S, **kw: dual_step(lam, (1 - 0.05) - S, lr=0.1, **kw)  # Algorithm 1, line 10, delta = 0.05
    assert step(1.0, S=0) == pytest.approx(1.095)                  # unsafe: lam rises by lr(1-delta)
    assert step(1.0, S=1) == pytest.approx(0.995)                  # safe: lam falls by lr*delta
    assert step(0.001, S=1) == 0.0                                 # projection onto lam >= 0
    assert step(2.0, S=0, lam_max=2.05) == 2.05                    # optional cap
    # At the fixed point the safe fraction is 1 - delta: 19 safe episodes and 1 unsafe leave lam unchanged.
    lam = 1.0
    for S in [1] * 19 + [0]:
        lam = step(lam, S)
    assert lam == pytest.approx(1.0)


def test_pid_dual_without_p_and_d_is_exactly_the_papers_step():
    S_seq = (np.random.default_rng(0).random(300) < 0.7).astype(float)
    for lam0, lam_max in ((0.0, None), (2.0, 2.5)):
        cfg = dict(lam0=lam0, lam_lr=0.1, lam_max=lam_max)
        sgd, pid = Dual(Config(**cfg, dual="sgd")), Dual(Config(**cfg, dual="pid", pid_kp=0.0, pid_kd=0.0))
        lam = lam0
        for S in S_seq:
            lam = max(0.0, lam - 0.1 * (S - (1 - 0.05)))  # Algorithm 1, line 10, as the paper writes it
            lam = lam if lam_max is None else min(lam, lam_max)
            assert sgd.step(S, g_sum=0.0) == pid.step(S, g_sum=0.0) == lam  # bit for bit; g_sum is not used


def test_the_default_dual_is_line_10_bit_for_bit():
    """The default Config's lam over 12 episodes of given S at delta = 0.05, computed by hand from
    lam <- max(0, lam - eta * (S - 0.95)) with eta = 1: +0.95 per unsafe episode, -0.05 per safe one."""
    dual = Dual(Config())
    assert (dual.cfg.dual, dual.cfg.dual_on, dual.cfg.lam_lr, dual.cfg.delta, dual.lam) == ("sgd", "episode", 1.0, 0.05, 0.0)
    S_seq = [0, 0, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1]
    by_hand = [0.95, 1.90, 1.85, 2.80, 2.75, 2.70, 2.65, 3.60, 3.55, 3.50, 3.45, 3.40]
    lams = [dual.step(float(S), g_sum=0.0) for S in S_seq]
    assert lams == pytest.approx(by_hand, abs=1e-12)
    lam, literal = 0.0, []
    for S in S_seq:  # line 10 as the paper writes it, in floats: bit for bit
        lam = max(0.0, lam - 1.0 * (S - (1 - 0.05)))
        literal.append(lam)
    assert lams == literal


def test_pid_dual_step_by_step():
    """I <- [I + eta * e]_+, S_avg <- a * S_avg + (1 - a) * S, lam = [I + Kp * e(S_avg) + Kd * max(0, rise of e)]_+,
    by hand over three episodes with eta = 0.1, a = 0.5, Kp = 2, Kd = 4, delta = 0.05."""
    dual = Dual(Config(dual="pid", lam_lr=0.1, pid_avg=0.5, pid_kp=2.0, pid_kd=4.0))
    # S = 0: I = 0.095; S_avg 0.95 -> 0.475, e = 0.475, rise 0.475: lam = 0.095 + 0.95 + 1.9
    # S = 0: I = 0.19;  S_avg -> 0.2375, e = 0.7125, rise 0.2375: lam = 0.19 + 1.425 + 0.95
    # S = 1: I = 0.185; S_avg -> 0.61875, e = 0.33125, no rise: lam = 0.185 + 0.6625
    assert [dual.step(S, 0.0) for S in (0.0, 0.0, 1.0)] == pytest.approx([2.945, 2.565, 0.8475])
    assert dual.terms == pytest.approx((0.185, 0.6625, 0.0))
    for _ in range(8):  # safe: S_avg passes 1 - delta, so the P term goes negative and lam goes below I, then to 0
        dual.step(1.0, 0.0)
    assert dual.terms[1] < 0 and dual.lam == max(0.0, sum(dual.terms)) < dual.integral
    defaults = Config(dual="pid")
    assert (defaults.pid_kp, defaults.pid_kd, defaults.pid_avg, defaults.lam_lr) == (50.0, 100.0, 0.95, 1.0)
    with pytest.raises(ValueError, match="--dual pid steps on S"):
        Config(dual="pid", dual_on="count")


def test_count_dual_with_N_0_and_a_budget_is_the_ppo_lagrangian_step_exactly():
    """lam <- [lam + eta_c * (C - d)]_+ on the episode's cost C (0/1 per step, so sum_t g_t = T - C with N = 0), the
    step of PPO-Lagrangian, with its step size in the cost's units (default 0.001, the study's step 2)."""
    assert Config(N=0, dual_on="count").lam_lr == 0.001
    costs = np.random.default_rng(1).choice([0, 0, 0, 1, 3, 40], size=200).astype(float)
    for d, lam0 in ((0.05, 0.0), (2.0, 1.5), (25.0, 0.0)):
        dual = Dual(Config(N=0, dual_on="count", budget=d, lam_lr=0.03, lam0=lam0))
        lam = lam0
        for C in costs:
            lam = max(0.0, lam + 0.03 * (C - d))
            assert dual.step(S=float(C == 0), g_sum=200 - C) == lam


def test_count_dual_default_is_theorem2s_threshold():
    cfg = Config(N=5, dual_on="count", delta=0.1)
    assert cfg.budget == 0.1 and cfg.name == "ball-run-N5-count-delta0.1-ppo-s0"
    dual = Dual(replace(cfg, lam0=1.0))
    # at sum_t g_t = T - N - delta, problem (5)'s constraint holds with equality: lam does not move
    assert dual.step(S=1.0, g_sum=cfg.horizon - cfg.N - cfg.delta) == pytest.approx(1.0, abs=1e-12)
    assert dual.step(S=1.0, g_sum=cfg.horizon - cfg.N) < 1.0 < dual.step(S=0.0, g_sum=cfg.horizon - cfg.N - 3)
    assert Config(N=0, dual_on="count", budget=2).name == "ball-run-N0-count-d2-ppo-s0"


def test_the_warm_up_holds_lam_then_steps_line_10_from_there():
    """--lam-warmup k: lam stays at lam0 and the dual makes no step in the first k episodes (S_avg of the PID does not
    move either); from episode k + 1 on it is the dual of a run that starts there, bit for bit, checkpoint included."""
    S_seq = (np.random.default_rng(2).random(60) < 0.6).astype(float)
    for dual_name in ("sgd", "pid"):
        cfg = Config(dual=dual_name, lam0=0.5, lam_warmup=20)
        warm, fresh = Dual(cfg), Dual(replace(cfg, lam_warmup=0))
        assert [warm.step(S, 0.0) for S in S_seq[:20]] == [0.5] * 20 and warm.avg == fresh.avg
        resumed = Dual(cfg)
        resumed.load_state_dict(warm.state_dict())
        assert [warm.step(S, 0.0) for S in S_seq[20:]] == [fresh.step(S, 0.0) for S in S_seq[20:]] != [0.5] * 40
        assert resumed.step(S_seq[20], 0.0) == Dual(replace(cfg, lam_warmup=0)).step(S_seq[20], 0.0)
    with pytest.raises(ValueError, match="--lam-warmup must be >= 0"):
        Config(lam_warmup=-1)


def test_unconstrained_dual_stays_at_zero():
    dual = Dual(Config(unconstrained=True, lam0=3.0, dual="pid"))
    assert [dual.step(S, 0.0) for S in (0.0, 0.0, 1.0)] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_theorem2_bound_eq8_for_every_N(name):
    prob = DISTRIBUTIONS[name]
    assert prob.sum() == pytest.approx(1.0)
    p_safe = prob[SEQUENCES.all(axis=1)].sum()
    for N in range(T):
        bound = 1 - (T - N) + expected_g_sum(prob, N)
        assert p_safe >= bound - 1e-12, (N, p_safe, bound)
    assert expected_g_sum(prob, T - 1) == pytest.approx(p_safe)  # the PSRL end of the bound is tight


def test_theorem2_threshold_implies_probabilistic_safety():
    """sum_t E[g_t] >= T - N - delta  =>  P(S = 1) >= 1 - delta, on a grid where the premise often holds."""
    checked = 0
    for p in np.linspace(0.9, 1.0, 41):
        prob = iid(p) if p < 1 else np.eye(1, len(SEQUENCES), len(SEQUENCES) - 1)[0]
        p_safe = prob[SEQUENCES.all(axis=1)].sum()
        for N in range(T):
            for delta in (0.01, 0.05, 0.2):
                if expected_g_sum(prob, N) >= T - N - delta:
                    checked += 1
                    assert p_safe >= 1 - delta - 1e-12
    assert checked > 50  # the premise held often enough for the check to mean something


@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_proposition3_constraint_value_non_increasing_in_N(name):
    assert (np.diff(G_SUMS, axis=1) <= 0).all()                               # path by path
    v_g = DISTRIBUTIONS[name] @ G_SUMS
    assert (np.diff(v_g) <= 1e-12).all()                                      # hence V_g(theta)


def test_clopper_pearson_lower_bound():
    assert clopper_pearson_lower(0, 50) == 0.0
    assert clopper_pearson_lower(10, 10) == pytest.approx(0.05 ** (1 / 10), abs=1e-9)  # closed form when k = n
    assert clopper_pearson_lower(9, 10) == pytest.approx(0.6058, abs=1e-4)             # standard table value
    assert clopper_pearson_lower(95, 100) < 0.95 < clopper_pearson_lower(199, 200)
