"""What a scenario's model says about its gain, derived once before a run.

- **Structural zeros**: elements of K that the steady Kalman gain of the filter's own
  model (F or its Jacobian at x0, H, Q, R, P0) leaves exactly zero, e.g. the cross-axis
  gains of decoupled constant-velocity axes. They get no output neuron and are never
  adapted.
- **Parity**: if the model is symmetric under a sign flip S of some states (f(S x) =
  S f(x)) with H S = D H, then K(S x) = S K(x) D, so element (i, j) is odd when
  S_i D_j = -1. An odd element has no constant part: it is read out as
  ``sign(x_c) * (network)`` with x_c a state the flip negates (Lorenz: K3 is odd in
  (x1, x2) -> (-x1, -x2)).
- **Adaptation gate**: the teacher-free adaptation moves K_ij only if the innovation
  sees state i within one step to first order in dt (column i of H or of H J_s, J_s the
  sensitivity transition, is nonzero). States seen only through another state (Lorenz
  X3, through X2) are not identifiable by the prediction error at this step size.
- **Measured elements**: K_ij where observation j measures state i alone (row j of H is
  the unit vector e_i) and R is diagonal. Then (H K)_jj = K_ij, and for any Kalman gain
  H K = I - R S^-1 with R <= S, so 0 <= K_ij < 1: a larger gain would put the posterior
  beyond the measurement. The box the adaptation keeps the gain in has its top at 1 there.
- **Inputs**: the state components the model's transition depends on, each coded as a
  magnitude (in the frame of the sign symmetry the pair x+ / x- reduces to |x|) and
  scaled by the range the noise-free model reaches.
"""
from __future__ import annotations

import numpy as np

ZERO_TOLERANCE = 1e-12
RANGE_LIMIT = 1e9                   # an input range beyond this is a model that diverged


def steady_gain(scenario, iterations: int = 500):
    """Gain and innovation covariance of the filters' (mismatched) KF after ``iterations``
    Riccati steps, linearised at the filters' initial estimate."""
    F = scenario.model.jacobian(np.asarray(scenario.x0, dtype=float))
    H, Q, R = scenario.H, scenario.Q, scenario.R
    P = np.array(scenario.P0, dtype=float)
    for _ in range(iterations):
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        IKH = np.eye(len(P)) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T     # Joseph form: stays PSD for an unstable F
    return K, S


def gain_elements(scenario) -> tuple[tuple[int, ...], tuple[float, ...]]:
    """Flat indices (i*m + j) of the gain elements that are not structurally zero, and
    the size |K_j| of each in the steady gain."""
    K, _ = steady_gain(scenario)
    flat = np.abs(K).reshape(-1)
    keep = np.flatnonzero(flat > ZERO_TOLERANCE * max(flat.max(), 1e-300))
    return tuple(int(i) for i in keep), tuple(float(flat[i]) for i in keep)


def odd_elements(model, elements) -> tuple[tuple[int, ...], int]:
    """(the elements odd under the model's sign symmetry, the state whose sign gives the
    parity), or ((), -1) when the model declares no symmetry or it makes nothing odd."""
    S = getattr(model, "sign_symmetry", None)
    if S is None:
        return (), -1
    S = np.asarray(S, dtype=float)
    H = np.asarray(model.H, dtype=float)
    D = np.empty(H.shape[0])
    for j, row in enumerate(H):
        signs = {float(s) for s, h in zip(S, row, strict=True) if h != 0}
        if len(signs) != 1:
            return (), -1                  # H S is not D H: the flip mixes what is observed
        D[j] = signs.pop()
    m = H.shape[0]
    odd = tuple(e for e in elements if S[e // m] * D[e % m] < 0)
    if not odd:
        return (), -1
    return odd, int(np.flatnonzero(S < 0)[0])


def seen_within_one_step(model, x) -> np.ndarray:
    """Per state: True if the innovation sees it within one step to first order in dt."""
    H = np.asarray(model.H, dtype=float)
    J = model.sensitivity_jacobian(np.asarray(x, dtype=float))
    reach = np.abs(H) + np.abs(H @ (J - np.eye(J.shape[0])))
    return reach.max(axis=0) > ZERO_TOLERANCE


def adapted_elements(model, x, elements, m: int) -> tuple[int, ...]:
    """The gain elements whose state the innovation sees within one step."""
    seen = seen_within_one_step(model, x)
    return tuple(e for e in elements if seen[e // m])


def measured_elements(H, R, elements) -> tuple[int, ...]:
    """The gain elements K_ij (flat i*m + j) whose observation j measures state i alone
    with unit weight (row j of H is e_i), when R is diagonal: the ones bounded by 1."""
    H, R = np.asarray(H, dtype=float), np.asarray(R, dtype=float)
    if np.any(R != np.diag(np.diag(R))):
        return ()
    m = H.shape[0]
    unit = np.eye(H.shape[1])
    return tuple(e for e in elements if np.array_equal(H[e % m], unit[e // m]))


def input_range(scenario, components, margin: float = 1.0) -> tuple[float, ...]:
    """Per coded component, ``margin`` x the largest |x_c| of the noise-free model run
    from x0 over the scenario's length (the range the compiler can know in advance)."""
    if not components:
        return ()
    x = np.array(scenario.x0, dtype=float)
    peak = np.abs(x[list(components)])
    with np.errstate(all="ignore"):
        for _ in range(scenario.T):
            x = scenario.model.f(x)
            seen = np.abs(x[list(components)])
            if not np.all(np.isfinite(x)) or seen.max() > RANGE_LIMIT:
                break                       # a model that diverges on this data: its range so far
            peak = np.maximum(peak, seen)
    return tuple(float(margin * p) if p > 0 else 1.0 for p in peak)


def derive(scenario) -> dict:
    """The structure fields of a scenario's ``NetworkConfig``."""
    model, m = scenario.model, scenario.m
    elements, scale = gain_elements(scenario)
    odd, parity = odd_elements(model, elements)
    inputs = tuple(getattr(model, "state_dependence", ()))
    x = np.asarray(scenario.x0, dtype=float) + 1.0      # a generic point for the structure
    return dict(gain_elements=elements, gain_scale=scale, odd_elements=odd, parity_state=parity,
                adapted_elements=adapted_elements(model, x, elements, m),
                measured_elements=measured_elements(scenario.H, scenario.R, elements),
                state_inputs=inputs, input_range=input_range(scenario, inputs))
