"""The weight of g in Algorithm 1's reward (line 3): both agents maximise r + w·g with w = `lagrangian_weight`."""


def lagrangian_weight(lam: float, gamma: float, reward_scale: float, in_reward_units: bool) -> float:
    """w, the weight of g_t in the reward r_t + w·g_t the agents maximise, from the dual variable λ.

    By default (lam_in_reward_units) λ is in units of the reward's scale u = (1 − γ)·σ_G, σ_G the running std of the
    discounted returns (`reward_scale`): w = λ·u, so that one η_λ serves tasks whose rewards differ 100-fold
    (docs/learner.md). Otherwise w = λ, the paper's literal r_t + λ·g_t.
    """
    return lam * (1 - gamma) * reward_scale if in_reward_units else lam
