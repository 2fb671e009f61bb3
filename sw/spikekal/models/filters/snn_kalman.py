"""SNN-Kalman (Juarez-Lora et al., Sensors 2022), re-implemented from its description.

Two push-pull networks, SNN+ and SNN-, each with n+m input LIF neurons and n*m output
LIF neurons behind a first-order synaptic conductance. A tanh push-pull encoder drives
input i of SNN+ with ``1 + tanh(f_i - b_i)`` and of SNN- with ``1 - tanh(f_i - b_i)``
(rheobase units, so a neuron fires only on its side of the slowly tracked base b_i).
The gain integrates the difference of the two networks' spike signals,
``K_j += thr_j (s+_j - s-_j)``, and R-STDP with the constant reward 1 moves the weights
(``dE = -E/tau_E + A (s_pre - s_post)``, ``dw = R E``). The SNN runs ``substeps`` ticks
of ``dt / substeps`` per filter step with the published time constants (membrane,
synapse, spike signal, eligibility 10 ms; refractory 2 ms) as power-of-two decays.

What drives the encoder (ours, docs/decisions.md): the factors of the one-step
innovation gradient ``g = (H J)^T dy_t dy_{t-1}^T`` (J the transition at the last
posterior), so SNN+ fires while successive innovations agree (the gain is too small)
and SNN- while they alternate (too large). The published inputs (dx, dy) carry no such
sign and their gain drifts.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.filters.base import missing
from spikekal.models.snn.arith import leak_factor

TAU_MEMBRANE = TAU_SYNAPSE = TAU_SIGNAL = TAU_ELIG = 0.010   # s, as published
REFRACTORY = 0.002                                          # s
SYNAPSE_GAIN = 4.0 / 3.0    # 20 mV per fully active maximal synapse over a 15 mV rheobase gap
W_MIN, W_MAX = 0.1, 1.0     # published bounds 0.1 mS..1 mS, in units of the maximum
RATE_PER_SECOND = 0.2       # weight change per second at unit eligibility (published constants)
BASE_STEP = 1e-5            # encoder base tracking per encoded sample, as published
RISE_TIME = 2.6             # s for a gain to move by its reference size at the full spike rate
                            # (published: 2e-3 /s against their EKF gain 5.2e-3, docs)
FEATURE_MEMORY = 0.01       # per-step weight of the running RMS that normalises the features


def _shift_for(tau: float, tick: float) -> int:
    """The decay shift whose time constant 2^k ticks is nearest to tau."""
    return max(0, int(round(np.log2(max(tau / tick, 1.0)))))


class SNNKalman:
    """The filter (filterpy convention); ``neurons`` = 2 (n+m + n*m)."""

    def __init__(self, model, x0, dt: float, seed: int, gain_scale, substeps: int = 8):
        self.model = model
        self.H = np.asarray(model.H, dtype=float)
        m, n = self.H.shape
        self.n, self.m = n, m
        self.x = np.array(x0, dtype=float).reshape(n)
        self.xh = self.x.copy()
        self.F = np.eye(n)
        self.K = np.zeros((n, m))
        self.P = self.Q = self.R = None
        n_in, n_out = n + m, n * m
        self.neurons = 2 * (n_in + n_out)
        self.substeps = substeps
        tick = dt / substeps
        self.keep_mem = leak_factor(_shift_for(TAU_MEMBRANE, tick))
        self.keep_syn = leak_factor(_shift_for(TAU_SYNAPSE, tick))
        self.keep_sig = leak_factor(_shift_for(TAU_SIGNAL, tick))
        self.keep_elig = leak_factor(_shift_for(TAU_ELIG, tick))
        self.refractory = int(round(REFRACTORY / tick))
        self.lr = RATE_PER_SECOND * tick
        self.base_step = BASE_STEP
        # a saturated spike signal moves K_j by |gain_scale_j| in RISE_TIME seconds
        self.thr = np.abs(np.asarray(gain_scale, dtype=float)).reshape(n_out) * tick / RISE_TIME
        rng = np.random.default_rng(seed)
        shape = (2,)  # axis 0: SNN+ and SNN-
        self.w = rng.uniform(0.0, W_MAX, size=shape + (n_out, n_in)).clip(W_MIN, W_MAX)
        # one population per network: n+m input neurons, then n*m output neurons
        self.n_in = n_in
        self.v = np.zeros(shape + (n_in + n_out,))
        self.ref = np.zeros(shape + (n_in + n_out,))
        self.sig = np.zeros(shape + (n_in + n_out,))
        self.elig = np.zeros(shape + (n_in + n_out,))    # low-pass of each neuron's signal
        self.sig_in, self.sig_out = self.sig[:, :n_in], self.sig[:, n_in:]
        self.g = np.zeros(shape + (n_out,))
        self.base = np.zeros(n_in)
        self.k = np.zeros(n_out)
        self.rms: np.ndarray | None = None   # running mean square of the features
        self.dy_prev: np.ndarray | None = None
        # the observation each state feeds most (H F at the start): its gain row's error
        self.paired = np.argmax(np.abs(self.H @ model.jacobian(self.x)), axis=0)

    def predict(self):
        """Prior ``xh = f(x)``; keeps ``F = df/dx`` at the posterior for the features."""
        self.F = self.model.jacobian(self.x)
        self.xh = self.model.f(self.x)

    def update(self, z):
        """Posterior from z; a missed frame is predict-only and breaks the innovation pair."""
        if missing(z):
            self.x = self.xh
            self.dy_prev = None
            self._run(np.zeros(self.n + self.m))
            return
        dy = np.asarray(z, dtype=float).reshape(self.m) - self.H @ self.xh
        features = np.zeros(self.n + self.m) if self.dy_prev is None else self._features(dy)
        self._run(features)
        self.K = self.k.reshape(self.n, self.m).copy()
        self.x = self.xh + self.K @ dy
        self.dy_prev = dy

    def _features(self, dy: np.ndarray) -> np.ndarray:
        """Elements of ``g = (H F)^T dy dy_prev^T`` (the descent direction of |dy|^2 in
        the last gain): state input i gets g_ik for its paired observation k, observation
        input k the lag-one innovation product dy_k dy_prev_k; each divided by its
        running RMS."""
        r = (self.H @ self.F).T @ dy
        c = self.dy_prev
        assert c is not None, "called from the second observation on"
        f = np.concatenate([r * c[self.paired], c * dy])
        rms = f * f if self.rms is None else self.rms  # the first pair sets the scale
        rms += FEATURE_MEMORY * (f * f - rms)
        self.rms = rms
        return f / np.sqrt(rms + 1e-300)

    def _run(self, features: np.ndarray):
        """Encode, then advance both networks ``substeps`` ticks; integrate the gain.

        Both layers tick together, so a spike reaches the next layer one tick later
        (a synaptic delay of dt / substeps). The pre-minus-post eligibility
        ``E_ji = lowpass(s_i - s_j)`` is separable: the population's low-passed
        signals, summed over the ticks, give the weight change once per step."""
        alpha = np.tanh(features - self.base)
        self.base += self.base_step * alpha
        n_in = self.n_in
        drive = np.zeros_like(self.v)
        drive[0, :n_in] = 1.0 + alpha                     # rheobase units
        drive[1, :n_in] = 1.0 - alpha
        a_mem = 1.0 - self.keep_mem
        a_syn = 1.0 - self.keep_syn
        a_elig = 1.0 - self.keep_elig
        w_syn = SYNAPSE_GAIN * self.w
        elig_sum = np.zeros_like(self.elig)
        out_sum = np.zeros_like(self.g)
        for _ in range(self.substeps):
            syn = np.matmul(w_syn, self.sig_in[:, :, None])[:, :, 0]
            self.g += (syn - self.g) * a_syn
            drive[:, n_in:] = self.g
            spikes = _lif_tick(self.v, self.ref, drive, a_mem, self.refractory)
            np.maximum(self.sig * self.keep_sig, spikes, out=self.sig)
            self.elig += (self.sig - self.elig) * a_elig
            elig_sum += self.elig
            out_sum += self.sig_out
        self.k += self.thr * (out_sum[0] - out_sum[1])
        reward = 1.0                                      # constant, as in their code
        pre_minus_post = elig_sum[:, None, :n_in] - elig_sum[:, n_in:, None]
        self.w += self.lr * reward * pre_minus_post
        np.clip(self.w, W_MIN, W_MAX, out=self.w)


def _lif_tick(v, ref, drive, a_mem, refractory) -> np.ndarray:
    """One LIF tick in place (rest 0, threshold 1, no integration while refractory);
    returns the spikes (boolean). Every drive is >= 0, so the membrane stays >= rest, the
    bound the published code enforces explicitly."""
    v += (drive * (ref <= 0) - v) * a_mem
    spikes = v >= 1.0
    v *= ~spikes
    ref -= 1
    ref[spikes] = refractory
    return spikes


def make_snn_kalman(scenario, substeps: int = 8) -> SNNKalman:
    """SNN-Kalman for a scenario (weights drawn with the scenario's seed); each gain
    element's step size is set by the size of the mismatched KF's steady gain (the
    filter's own Q, R; no truth)."""
    from spikekal.models.structure import steady_gain

    seed = 0 if scenario.seed is None else scenario.seed
    K_ref, _ = steady_gain(scenario)
    return SNNKalman(scenario.model, scenario.x0, scenario.dt, seed, K_ref, substeps)
