"""Spike traces, eligibility and reward-modulated STDP (paper eq. 14-16).

Per tick t the traces follow ``x_pre = x_pre (1 - 2^-k_trace) + s_pre`` (post alike) and
the eligibility of synapse (post j, pre i)
``e_ji = e_ji (1 - 2^-k_elig) + A+ s_post_j(t) x_pre_i(t-1) - A- x_post_j(t-1) s_pre_i(t)``:
potentiation when a post spike follows pre activity, depression when a pre spike
follows post activity (the one-tick synaptic delay makes ``x_pre(t-1)`` the causal
trace). These are linear recurrences, so one filter step's T ticks are evaluated at
once from the recorded spike masks with powers of the decay factors: the same
arithmetic, fewer NumPy calls. A reward then moves the weights, ``dw = 2^-k_lr R_j e_ji``.
"""
from __future__ import annotations

import numpy as np

from spikekal.snn.arith import leak_factor


def decay_matrix(keep: float, ticks: int) -> np.ndarray:
    """``L[t, u] = keep^(t-u)`` for u <= t: trace(t) = L @ spikes + keep^(t+1) trace(-1)."""
    t = np.arange(ticks)
    power = t[:, None] - t[None, :]
    return np.where(power >= 0, keep ** np.maximum(power, 0), 0.0)


class Eligibility:
    """Pre/post traces and eligibility of one fully connected layer, advanced a whole
    filter step (T ticks) at a time from the recorded spike masks."""

    def __init__(self, n_post: int, n_pre: int, ticks: int, k_trace: int, k_elig: int,
                 k_plus: int, k_minus: int):
        keep_t, keep_e = leak_factor(k_trace), leak_factor(k_elig)
        self.trace_matrix = decay_matrix(keep_t, ticks)
        self.trace_carry = keep_t ** np.arange(1, ticks + 1)
        # weight of tick t's contribution to the eligibility at the end of the step
        self.elig_weight = keep_e ** np.arange(ticks - 1, -1, -1)
        self.elig_keep = keep_e ** ticks
        self.a_plus, self.a_minus = 2.0 ** -k_plus, 2.0 ** -k_minus
        self.pre = np.zeros(n_pre)
        self.post = np.zeros(n_post)
        self.e = np.zeros((n_post, n_pre))

    def advance(self, s_pre: np.ndarray, s_post: np.ndarray):
        """One filter step from spike masks ``s_pre`` (T x n_pre) and ``s_post`` (T x n_post)."""
        pre = self.trace_matrix @ s_pre + np.outer(self.trace_carry, self.pre)
        post = self.trace_matrix @ s_post + np.outer(self.trace_carry, self.post)
        pre_before = np.vstack([self.pre, pre[:-1]])     # x_pre(t-1)
        post_before = np.vstack([self.post, post[:-1]])  # x_post(t-1)
        w = self.elig_weight[:, None]
        self.e = (self.elig_keep * self.e
                  + self.a_plus * (s_post * w).T @ pre_before
                  - self.a_minus * (post_before * w).T @ s_pre)
        self.pre, self.post = pre[-1], post[-1]


def reward_update(weights: np.ndarray, eligibility: np.ndarray, reward: np.ndarray,
                  k_lr: int, w_min: float, w_max: float) -> None:
    """R-STDP: ``w += 2^-k_lr * R_j * e_ji`` in place, clipped to [w_min, w_max]."""
    weights += (2.0 ** -k_lr) * reward[:, None] * eligibility
    np.clip(weights, w_min, w_max, out=weights)


def saturating_reward(error: np.ndarray, k: int) -> np.ndarray:
    """Reward ``sat(error * 2^k, +-1)``: proportional near zero, saturating far away
    (the shift-and-clamp stand-in for tanh(error / s) that integer hardware can do)."""
    return np.clip(error * 2.0 ** k, -1.0, 1.0)
