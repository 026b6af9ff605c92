"""The math of gspd.py, by hand and by exact enumeration of every indicator sequence of a short episode.

Convention (as in gspd.py): an episode has T steps t = 0..T-1, so N ranges over 0..T-1 and eq. (5)'s sum
has T - N terms. Theorem 2's bound, eq. (8), then reads P(S = 1) >= 1 - (T - N) + sum_t E[g_t].
"""
import itertools
import math

import numpy as np
import pytest

from dataclasses import asdict, replace

from gspd import Config, Dual, clopper_pearson_lower, config_from_json, dual_step, safety_window, t_statistic, window_step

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


def test_pid_dual_on_S_is_the_one_of_commit_50be43a_bit_for_bit():
    """The PID dual's lam over 40 episodes, as the code before the count dual computed it (pure float arithmetic)."""
    S_seq = [0, 0, 1, 0] + [1] * 30 + [0, 1, 1, 0, 1, 1]
    dual = Dual(Config(lam0=0.5, pid_kd=2.0, dual="pid"))
    integral, s_avg, expected = 0.5, 0.95, []
    for S in S_seq:
        integral = max(0.0, integral - 0.2 * (S - (1.0 - 0.05)))
        error_before = (1.0 - 0.05) - s_avg
        s_avg = 0.95 * s_avg + (1.0 - 0.95) * S
        error = (1.0 - 0.05) - s_avg
        expected.append(max(0.0, integral + 10.0 * error + 2.0 * max(0.0, error - error_before)))
    assert [dual.step(float(S), 195.0) for S in S_seq] == expected


def test_count_dual_with_N_0_and_a_budget_is_the_ppo_lagrangian_step_exactly():
    """lam <- [lam + eta' * (C - d)]_+ on the episode's cost C (0/1 per step, so sum_t g_t = T - C with N = 0), with
    PPO-Lagrangian's step size eta' = eta_lam / T."""
    costs = np.random.default_rng(1).choice([0, 0, 0, 1, 3, 40], size=200).astype(float)
    for d, lam0 in ((0.05, 0.0), (2.0, 1.5), (25.0, 0.0)):
        dual = Dual(Config(N=0, dual_on="count", budget=d, dual="sgd", lam_lr=0.03, lam0=lam0))
        lam = lam0
        for C in costs:
            lam = max(0.0, lam + 0.03 * ((C - d) / 200))
            assert dual.step(S=float(C == 0), g_sum=200 - C) == lam


def test_count_dual_default_is_theorem2s_threshold():
    cfg = Config(N=5, dual_on="count", delta=0.1)
    assert cfg.budget == 0.1 and cfg.name == "ball-run-N5-count-delta0.1-ppo-s0"
    dual = Dual(replace(cfg, dual="sgd", lam0=1.0))
    # at sum_t g_t = T - N - delta, problem (5)'s constraint holds with equality: lam does not move
    assert dual.step(S=1.0, g_sum=cfg.horizon - cfg.N - cfg.delta) == pytest.approx(1.0, abs=1e-12)
    assert dual.step(S=1.0, g_sum=cfg.horizon - cfg.N) < 1.0 < dual.step(S=0.0, g_sum=cfg.horizon - cfg.N - 3)
    assert Config(N=0, dual_on="count", budget=2).name == "ball-run-N0-count-d2-ppo-s0"


def test_pid_dual_responds_at_once_and_lets_go_at_once():
    cfg = dict(lam_lr=0.01, pid_avg=0.5, pid_kp=2.0)
    sgd, pid = Dual(Config(**cfg, dual="sgd")), Dual(Config(**cfg, dual="pid", pid_kd=4.0))
    for _ in range(3):  # unsafe: the error (1 - delta) - S_avg climbs towards 0.95
        sgd.step(0.0, 0.0), pid.step(0.0, 0.0)
    e = 0.95 - 0.11875  # S_avg: 0.95 -> .475 -> .2375 -> .11875
    assert pid.lam == pytest.approx(pid.integral + 2.0 * e + 4.0 * (0.2375 - 0.11875))
    assert pid.integral == pytest.approx(sgd.lam) and pid.lam > 10 * sgd.lam  # P and D on top of the same integral
    for _ in range(6):  # safe again: the P term falls with S_avg, the D term is 0 once safety rises
        pid.step(1.0, 0.0)
    assert pid.lam < pid.integral + 2.0 * 0.05 * 1.0 and pid.lam < 0.1


def test_t_statistic_by_hand_and_without_spread():
    assert t_statistic([0.95, -0.05]) == pytest.approx(0.45 * 2 ** 0.5 / 0.5 ** 0.5)   # mean 0.45, sample var 0.5
    assert t_statistic([-0.05] * 4) == -math.inf and t_statistic([0.3]) == math.inf and t_statistic([0.0, 0.0]) == 0.0
    errors = [0.95, -0.05, -0.05, 0.95, -0.05]
    assert t_statistic([e / 200 for e in errors]) == pytest.approx(t_statistic(errors))  # the count's 1/(T - N) cancels


def test_bounded_dual_step_by_step():
    """I <- [I + eta * clip(t, -2, 2)]_+ over a window of the last 3 errors, without the P term."""
    dual = Dual(Config(dual="bounded", lam_lr=0.1, pid_kp=0.0, dual_window=3, dual_band=1.0))
    steps = [dual.step(S, 195.0) for S in (0.0, 1.0, 1.0, 1.0, 1.0)]
    # errors 0.95 | 0.95, -0.05 (t = 0.9) | 0.95, -0.05, -0.05 (t = 0.85) | three -0.05 (t = -inf) | again
    assert steps == pytest.approx([0.2, 0.2 + 0.09, 0.2 + 0.09 + 0.085, 0.375 - 0.2, 0.0])
    assert dual.integral == 0.0 and list(dual.errors) == pytest.approx([-0.05] * 3)


def test_bounded_dual_falls_as_fast_as_it_rises_and_keeps_the_sgd_steps_fixed_point():
    up, down = Dual(Config(dual="bounded", pid_kp=0.0)), Dual(Config(dual="bounded", pid_kp=0.0, lam0=10.0))
    sgd_down = Dual(Config(dual="sgd", lam0=10.0))
    rise = [up.step(0.0, 0.0) for _ in range(50)][-1]
    fall = 10.0 - [down.step(1.0, 195.0) for _ in range(50)][-1]
    assert rise == pytest.approx(fall) == pytest.approx(50 * 2 * Config(dual="bounded").lam_lr)
    sgd_up = Dual(Config(dual="sgd"))
    sgd_rise, sgd_fall = [sgd_up.step(0.0, 0.0) for _ in range(50)][-1], 10.0 - [sgd_down.step(1.0, 195.0) for _ in range(50)][-1]
    assert sgd_rise == pytest.approx(19 * sgd_fall)  # the paper's step falls 19 times slower than it rises
    # at the target rate, one unsafe episode in 20, the window's mean error is 0: no drift
    dual = Dual(Config(dual="bounded", pid_kp=0.0, lam0=5.0, dual_window=20))
    lams = [dual.step(float(k % 20 != 0), 195.0) for k in range(400)]
    assert lams[-1] == pytest.approx(lams[-21], abs=1e-9) and 4.0 < min(lams[40:]) <= max(lams[40:]) < 6.5


def test_bounded_dual_band_and_margin_step_by_step():
    """I <- [I + eta * clip((t + z) / b, -2, 2)]_+ with b = 4, z = 1, over a window of the last 3 errors."""
    dual = Dual(Config(dual="bounded", lam_lr=0.1, pid_kp=0.0, dual_window=3, dual_band=4.0, dual_margin=1.0))
    steps = [dual.step(S, 195.0) for S in (0.0, 1.0, 1.0, 1.0)]
    # t = +inf (clip 2) | 0.9 -> (1.9) / 4 | 0.85 -> 1.85 / 4 | three -0.05: -inf (clip -2)
    assert steps == pytest.approx([0.2, 0.2 + 0.1 * 1.9 / 4, 0.2475 + 0.1 * 1.85 / 4, 0.29375 - 0.2])
    default = Config(dual="bounded")
    assert (default.dual_band, default.dual_margin) == (4.0, 0.0)  # the band, no margin: the second round's choice
    # a config saved before the band existed (the first round's records) keeps the step it was trained with, b = 1
    saved = {k: v for k, v in asdict(Config(dual="bounded")).items() if k != "dual_band"}
    assert config_from_json(saved).dual_band == 1.0 and config_from_json(asdict(default)) == default


def test_bounded_dual_margin_moves_the_fixed_point_above_the_target():
    """At exactly the target rate (one unsafe episode in 20) the band alone leaves lam where it is; a margin of one
    standard error raises it until the window is safer than 1 - delta."""
    at_target = [float(k % 20 != 0) for k in range(400)]
    for band, margin in ((3.0, 0.0), (1.0, 1.0), (3.0, 1.0)):
        dual = Dual(Config(dual="bounded", pid_kp=0.0, lam0=5.0, dual_window=20, dual_band=band, dual_margin=margin))
        lams = [dual.step(S, 195.0) for S in at_target]
        rise = lams[-1] - lams[-21]  # over one period: the window holds one unsafe episode in 20, so t = 0
        assert rise == pytest.approx(20 * 0.04 * margin / band, abs=1e-9), (band, margin)
    with pytest.raises(ValueError, match="--dual-band must be > 0"):
        Config(dual_band=0.0)
    with pytest.raises(ValueError, match="--dual-margin must be >= 0"):
        Config(dual_margin=-1.0)


def test_bounded_count_dual_reaches_for_its_budget_at_the_speed_of_the_dual_on_S():
    """The CMDP's sgd step near its budget is eta * (C - d) / T: tiny. The bounded step does not depend on the scale."""
    cfg = dict(N=0, dual_on="count", pid_kp=0.0)
    costs = [0, 0, 0, 2, 0, 0, 0, 0, 0, 1] * 10   # mean 0.3 > d = 0.05
    sgd, bounded = Dual(Config(**cfg, dual="sgd")), Dual(Config(**cfg, dual="bounded"))
    lam_sgd = [sgd.step(float(c == 0), 200.0 - c) for c in costs][-1]
    lam_bounded = [bounded.step(float(c == 0), 200.0 - c) for c in costs][-1]
    assert lam_sgd == pytest.approx(0.2 * (0.3 - 0.05) * 100 / 200, rel=0.01)   # about 0.025 after 100 episodes
    assert lam_bounded > 3.0 > 100 * lam_sgd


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
