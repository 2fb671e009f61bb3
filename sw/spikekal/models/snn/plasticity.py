"""Eligibility traces and reward-modulated STDP (paper eq. 14-16), as ``nfu.elig`` and
``nfu.reward`` do them.

After each tick, for synapse (post j, pre i), with the traces and spikes of that tick:
``e_ji = e_ji (1 - 2^-k_elig) + A+ s_post_j tr_pre_i - A- s_pre_i tr_post_j``:
potentiation when a post spike meets recent pre activity, depression the other way.
A reward then moves the weights, ``w_ji += 2^-k_lr R_j e_ji``, clipped to the bounds;
synapses outside ``plastic`` (a fixed zero) never move.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.snn.arith import leak_factor


class Eligibility:
    """The eligibility of one layer (post x pre)."""

    def __init__(self, n_post: int, n_pre: int, k_elig: int, a_plus: float, a_minus: float):
        self.keep = leak_factor(k_elig)
        self.a_plus, self.a_minus = a_plus, a_minus
        self.e = np.zeros((n_post, n_pre))

    def advance(self, s_pre, tr_pre, s_post, tr_post) -> None:
        """One tick's update from that tick's spikes and (already updated) traces."""
        e = self.e
        e *= self.keep
        if self.a_plus:
            e += self.a_plus * np.outer(s_post, tr_pre)
        if self.a_minus:
            e -= self.a_minus * np.outer(tr_post, s_pre)


def reward_update(weights: np.ndarray, eligibility: np.ndarray, reward: np.ndarray,
                  k_lr: int, w_min: float, w_max: float, plastic: np.ndarray) -> None:
    """R-STDP in place: ``w += 2^-k_lr R_j e_ji`` where ``plastic``, clipped to [w_min, w_max]."""
    weights += (2.0 ** -k_lr) * reward[:, None] * eligibility * plastic
    np.clip(weights, w_min, w_max, out=weights)
