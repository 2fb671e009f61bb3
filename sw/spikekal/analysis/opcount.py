"""Operations per filter step: multiply-accumulates, divisions and NFU instructions.

The count follows the structure a compiler that knows every constant exploits (docs/
spikekal.md, "Cost"): a product with a structural zero is skipped, a product with a
constant +-1 is an addition, a product of two constants is folded at compile time,
symmetric results (P, S, the normalisers) are computed once per pair. Matrices are
described by patterns of ZERO / ONE (+-1) / CONST / VAR entries, and each kernel is
executed on patterns, so the count is the kernel's, not a formula beside it. Power-of-
two scalings are shifts and count as no multiply.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.patterns import (VAR, ZERO, add, covariance_pattern, gain_pattern, mul,
                                      pattern, transition_pattern, variable)

def inverse_cost(m: int) -> tuple[int, int]:
    """(MACs, divisions) of the teacher's S^-1: by its adjugate and one reciprocal of the
    determinant (m <= 3), else its LDL^T factorisation with a reciprocal per pivot (the
    triangular solves are counted with K = P H^T S^-1)."""
    if m == 1:
        return 0, 1
    if m == 2:
        return 1 + 3, 1                 # det = a d - b^2, then three distinct entries scaled
    if m == 3:
        return 6 * 2 + 3 + 6, 1         # six cofactors, det by the first row, six entries scaled
    return ldl_cost(m), m


def ldl_cost(b: int) -> int:
    """MACs of an LDL^T factorisation of a symmetric b x b matrix: per column j the pivot
    (j products), each entry below it (j products) and its scaling by 1/D_j."""
    return sum(j + (b - 1 - j) * (j + 1) for j in range(b))


def block_solve_cost(b: int) -> tuple[int, int]:
    """(MACs, divisions) of one adaptation block step of b elements: the adjugate over a
    power-of-two determinant (b <= 2), else LDL^T, L y = g, z = y / D, L^T d = z."""
    if b <= 2:
        return {1: 0, 2: 2 + 4}[b], 0
    return ldl_cost(b) + b * (b - 1) + b, b


class KalmanCost:
    """Cost of one KF/EKF step, run on patterns until the covariance pattern is stable."""

    def __init__(self, scenario, gain_elements):
        model = scenario.model
        n, m = scenario.n, scenario.m
        self.H = pattern(scenario.H)
        self.Q, self.R = pattern(scenario.Q), pattern(scenario.R)
        self.F = transition_pattern(scenario)
        if scenario.nonlinear:
            self.model_macs = model.jacobian_cost()     # F(x), its derivative, then F(x) x
        else:
            self.model_macs = mul(self.F, variable((n, 1)))[1]
        self.K = gain_pattern(n, m, gain_elements)
        self.n, self.m = n, m
        self.P = covariance_pattern(scenario, gain_elements)

    def _predict(self, P):
        FP, a = mul(self.F, P)
        FPF, b = mul(FP, self.F.T, symmetric=True)
        return add(FPF, self.Q), a + b

    def _update(self, P):
        H, K = self.H, self.K
        macs = mul(H, variable((self.n, 1)))[1]          # innovation z - H xh
        PHt, a = mul(P, H.T)
        _S, b = mul(H, PHt, symmetric=True)
        inv_macs, divisions = inverse_cost(self.m)
        _, c = mul(PHt * (K != ZERO), variable((self.m, self.m)))   # K = P H^T S^-1
        _, d = mul(K, variable((self.m, 1)))                        # x += K y
        KH, e = mul(K, H)
        IKH = add(pattern(np.eye(self.n)), KH)
        A, f = mul(IKH, P)
        AP, g = mul(A, IKH.T, symmetric=True)                       # Joseph form
        KR, h = mul(K, self.R)
        KRK, i = mul(KR, K.T, symmetric=True)
        return add(AP, KRK), macs + a + b + inv_macs + c + d + e + f + g + h + i, divisions

    def step(self) -> dict:
        """MACs and divisions of one observed step."""
        P, predict = self._predict(self.P)
        _, update, divisions = self._update(P)
        return {"macs": self.model_macs + predict + update, "divisions": divisions, "nfu": 0}


def spikekal_step(scenario, cfg, training: bool) -> dict:
    """Cost of one observed Spike-Kal step (the teacher's step included while training)."""
    model = scenario.model
    n, _m = scenario.n, scenario.m
    H = pattern(scenario.H)
    prior = model.prior_cost() if scenario.nonlinear else mul(pattern(model.F), variable((n, 1)))[1]
    macs = prior + mul(H, variable((n, 1)))[1]              # prior, innovation
    macs += len(cfg.state_inputs)                           # |x_c| scaled (the parity is a
                                                            # sign test; a_j r_j is a shift,
                                                            # + c_j an add)
    macs += len(cfg.gain_elements)                          # posterior x = xh + K e
    layers = 2 if cfg.odd_elements and len(cfg.odd_elements) < cfg.n_outputs else 1
    nfu = len(cfg.state_inputs) + cfg.ticks * (1 + layers * (2 if training else 1)) + cfg.n_outputs
    if training:
        nfu += cfg.n_outputs                                # nfu.reward per output neuron
    adaptation, divisions = adaptation_cost(scenario, cfg, solve=not training)
    cost = {"macs": macs + adaptation, "divisions": divisions, "nfu": nfu}
    if training:
        teacher = KalmanCost(scenario, cfg.gain_elements).step()
        cost["macs"] += teacher["macs"]
        cost["divisions"] = teacher["divisions"]       # the block steps wait for the end
    return cost


def adaptation_cost(scenario, cfg, solve: bool) -> tuple[float, float]:
    """(MACs, divisions) per step of the prediction-error method: every step the
    sensitivities, the gradient and e^2; every ``pem_every``-th step the normaliser (and
    the block solves after the teacher phase), so those count 1/D (the mean over the
    period)."""
    if not cfg.adapt or not cfg.adapted_elements:
        return 0, 0
    model = scenario.model
    n, m = scenario.n, scenario.m
    H = pattern(scenario.H)
    x = np.asarray(scenario.x0, dtype=float) + 1.0
    J = pattern(model.sensitivity_jacobian(x), variable=scenario.nonlinear)
    K = np.zeros(n * m, dtype=int)
    K[list(cfg.gain_elements)] = VAR
    K = K.reshape(n, m)
    macs = model.sensitivity_jacobian_cost() if scenario.nonlinear else 0
    supports = []
    for e in cfg.adapted_elements:
        psi = np.zeros((n, 1), dtype=int)
        psi[e // m] = VAR
        for _ in range(n + 1):                              # structural support of psi
            psi = add(psi, mul(J, psi)[0])
        Hpsi, a = mul(H, psi)
        _, b = mul(K, Hpsi)                                 # (I - K H) psi
        _, c = mul(J, psi)                                  # psi <- J (...)
        macs += a + b + c + int((Hpsi != ZERO).sum())       # + gradient e . H psi
        supports.append(Hpsi[:, 0] != ZERO)
    macs += m                                               # e^2 (variance, outlier test)
    periodic, divisions = 0, 0
    obs = np.array(cfg.adapted_elements) % m
    for j in set(obs.tolist()):
        block = [s for s, o in zip(supports, obs, strict=True) if o == j]
        b = len(block)
        periodic += sum(int((block[p] & block[q]).sum())             # Psi Psi^T
                        for p in range(b) for q in range(p, b))
        if solve:
            solve_macs, solve_divisions = block_solve_cost(b)
            periodic += solve_macs + 1                                 # + the ridge
            divisions += solve_divisions
    return macs + periodic / cfg.pem_every, (divisions / cfg.pem_every if divisions else 0)


def step_costs(scenario, cfg) -> dict[str, dict]:
    """Per method, the operations of one observed step."""
    from spikekal.models.methods import kalman_name

    return {kalman_name("KF", scenario): KalmanCost(scenario, cfg.gain_elements).step(),
            "Spike-Kal (teacher phase)": spikekal_step(scenario, cfg, training=True),
            "Spike-Kal (after training)": spikekal_step(scenario, cfg, training=False)}
