"""The one network configuration of Spike-Kal, shared by the float model, the golden
fixed-point model, the compiler and the gateware generator.

Every decay is a right shift (``x -= x >> k``: time constant about 2^k ticks), every
learning rate is a right shift, every weight and state bound is explicit, so the float
model and the integer model are the same algorithm. Values are in units of the firing
threshold (``v_th``), which the fixed-point formats map to a power of two. The fields
that follow from the scenario's model (which gain elements exist, which are odd under
its symmetry, which the adaptation moves, which state components drive the inputs) are
derived by ``spikekal.models.structure`` and stored here, so every consumer sees the
same network.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from spikekal.errors import UserError

SHIFT_RANGE = (0, 15)  # a decay or rate shift the 16-bit-shift unit can do
EVIDENCE_KINDS = {"nu": 1, "lag": 2}   # evidence kind -> input neurons per channel
TEACHER_PHASES = ("steps", "observations")   # what n_train counts (NetworkConfig.teacher_phase)
GAP_CLASSES_MAX = 16   # NetworkConfig.gap_classes: the last class from 2^15 - 1 missed frames
# the fields the scenario's model gives (the dimensions, and spikekal.models.structure's):
# no model file's [network] table or exploration knob sets them
DERIVED_FIELDS = ("n_state", "n_obs", "gain_elements", "gain_scale", "odd_elements",
                  "parity_state", "adapted_elements", "measured_elements", "state_inputs",
                  "input_range")
# the evidence inputs' fields (issue 21): only the float model implements them (not the
# golden model, the compiler or the firmware), so nothing that runs on the machine has them
FLOAT_ONLY_FIELDS = ("evidence_inputs", "k_ev_var", "k_ev_range", "k_lag_range", "w_evidence",
                     "evidence_plastic", "pem_evidence", "lag_prior", "k_pem_ev", "pem_tie_lag")
_SHIFT_FIELDS = (
    "k_mem", "k_cur", "k_trace", "k_elig", "k_dec",
    "k_ev_var", "k_ev_range", "k_lag_range", "k_pem_ev",
    "k_lr_w", "k_lr_c", "k_lr_settle", "k_lr_gap", "k_pem_mu", "k_pem_lambda", "k_pem_ridge",
    "k_box",
)


@dataclass(frozen=True)
class NetworkConfig:
    """Dimensions, structure, neuron constants, plasticity and adaptation constants."""

    n_state: int                 # n: state dimension
    n_obs: int                   # m: observation dimension
    # structure (derived from the model: spikekal.models.structure)
    gain_elements: tuple[int, ...] = ()      # flat indices i*m+j of K with an output neuron
    gain_scale: tuple[float, ...] = ()       # |steady gain| of each element (its read-out size)
    odd_elements: tuple[int, ...] = ()       # elements odd under the model's sign symmetry
    parity_state: int = -1                   # state whose sign gives the parity (-1: none)
    adapted_elements: tuple[int, ...] = ()   # elements the teacher-free adaptation moves
    measured_elements: tuple[int, ...] = ()  # K_ij of a state i that observation j measures
                                             # alone: the box's top is at most 1
    state_inputs: tuple[int, ...] = ()       # state components coded by input neurons
    input_range: tuple[float, ...] = ()      # |x_c| that drives an input neuron at drive_max
    # neuron dynamics (integrate-and-fire, reset by subtraction: a linear rate code)
    ticks: int = 8               # T: SNN ticks per filter step (power of two)
    k_mem: int = 15              # membrane leak 2^-15 per tick: integrate-and-fire
    k_cur: int = 1               # synaptic current halves per tick: one weight of charge per spike
    v_th: float = 1.0            # firing threshold (the unit of every state)
    v_sat: float = 512.0         # |membrane| and |current| saturate here (the NFU's 24-bit
                                 # V at q_v)
    drive_max: float = 0.875     # largest direct-current drive (x threshold per tick)
    bias_drive: float = 0.5      # the bias neuron's drive: it fires every other tick
    # traces and eligibility (paper eq. 14-16)
    k_trace: int = 2             # pre/post spike traces, tau ~ 4 ticks
    k_elig: int = 6              # eligibility decay per tick, tau ~ 64 ticks (8 steps)
    a_plus: float = 1.0          # potentiation amplitude (post spike after pre trace)
    a_minus: float = 0.0         # depression amplitude (pre spike after post trace)
    # decoder: d_j leaky integral of output spikes, r_j = d_j 2^-k_dec,
    # K_j = parity_j (a_j r_j + c_j) with a fixed read-out slope a_j (a power of two)
    k_dec: int = 6               # decoder decay per tick, tau ~ 64 ticks (8 steps)
    # teacher phase
    n_train: int = 100           # teacher-guided steps
    teacher_phase: str = "steps"   # n_train (and n_settle) count "steps", or "observations"
                                   # only (a missed frame then does not count; docs/spikekal.md)
    n_settle: int = 50           # first teacher steps: only the decoder constants follow it
    # gap classes: an observed step after g missed frames is of class
    # min(floor(log2(g + 1)), gap_classes - 1), each with its own decoder constants and box
    # (docs/spikekal.md, "Gap classes"; 1: one class, the constants of every step)
    gap_classes: int = 1
    k_lr_gap: int = 2            # a class above 0 follows the teacher at 2^-k after its first
    k_lr_settle: int = 0         # decoder constant rate while settling (0: equal the teacher)
    k_lr_c: int = 8              # decoder constant rate 2^-k while the weights learn
    k_lr_w: int = 5              # weight rate 2^-k of R-STDP
    k_reward: int = 0            # reward R_j = (gain error) * 2^k, not saturated
    w_min: float = -2.0          # weight bounds (x threshold per input spike)
    w_max: float = 2.0
    w_init: float = 0.25         # initial weight of a state input's synapse (the output must
                                 # fire to learn)
    w_bias: float = 1.0          # initial weight of the bias neuron's synapses (even outputs)
    # teacher-free adaptation (recursive prediction-error method)
    adapt: bool = True           # run the teacher-free adaptation after the teacher phase
    k_pem_mu: int = 10           # mu = 2^-k, Gauss-Newton step size
    pem_t0: int = 0              # mu = max(2^-k, 1 / (t - n_train + t0)) if t0 > 0, 1/t a
                                 # power of two
    k_pem_lambda: int = 8        # forgetting factor lambda = 1 - 2^-k of the normaliser
    k_pem_ridge: int = 6         # Levenberg damping 2^-k of a block's mean diagonal
    pem_warmup: int = 64         # steps of sensitivity build-up before the first step
    pem_step_max: float = 0.02   # guard: largest change of one K element per step
    pem_outlier: float = 4.0     # guard: skip steps whose innovation exceeds this many sigma
    k_pem_fall: int = 0          # a step that takes a gain towards zero (against the sign of
                                 # its box's top) is scaled by 1 - 2^-k (1: a half, 2: three
                                 # quarters): a gain falls slower than it rises (0: alike)
    k_box: int = 3               # guard: K stays within 2^+-k of the teacher's last gain
    pem_every: int = 8           # D: normaliser, variance and block steps every D-th step
                                 # (a power of two, 2^k <= 2^k_pem_lambda) on the gradient
                                 # summed over the D steps
    pem_stagger: bool = True     # channel j's block step at steps = j (mod D), not all at 0
    # evidence inputs (issue 21; off by default, float model only: the fixed-point model,
    # the compiler and the firmware do not implement them). Per observation channel, in
    # this order: "nu" the squared normalised innovation nu^2 / v, "lag" its lag product
    # nu_t nu_{t-1} / v as a push-pull pair (positive part, negative part); v the running
    # innovation variance, its reciprocal a power of two (a shift).
    evidence_inputs: tuple[str, ...] = ()
    k_ev_var: int = 6            # v += (nu^2 - v) 2^-k: 64-step innovation variance
    k_ev_range: int = 2          # nu^2 / v that drives a "nu" input at drive_max: 2^k
    k_lag_range: int = 1         # |lag| / v that drives a "lag" input at drive_max: 2^k
    w_evidence: float = 0.0      # initial weight of an evidence input's synapses
    evidence_plastic: bool = True   # R-STDP moves the evidence synapses in the teacher phase
    pem_evidence: bool = True    # the teacher-free adaptation also moves the evidence
                                 # coefficients (the network's evidence weights)
    lag_prior: float = 0.0       # > 0: at the end of the teacher phase the lag pair's
                                 # coefficient of every even element is set to
                                 # +-lag_prior |K*_j| (K* the teacher's last gain)
    k_pem_ev: int = 3            # ... at 2^-k of the Gauss-Newton step
    pem_tie_lag: bool = True     # ... a lag pair as one signed coefficient (+b, -b)
    # fixed-point formats: fraction bits of each quantity's 32-bit word (fixed-point.md);
    # q_x, q_p, q_psi, q_n, q_s, q_a follow the data (spikekal.models.fixedpoint.formats.derive)
    q_x: int = 16                # state, prior, observation, innovation
    q_p: int = 16                # covariances P, Q, R, S and the innovation variance
    q_psi: int = 14              # prediction-error sensitivities psi
    q_n: int = 10                # normaliser N and gradient g
    q_s: int = 16                # the determinant of S (m >= 2) and P H^T adj(S); may be < 0
    q_a: int = 16                # the adjugate (cofactors) of S (m >= 2); may be < 0
    scale_det_s: bool = False    # m = 2: det S and P H^T adj S shifted right at run time
                                 # (a sparse track's det S spans 1e6-1e17; docs/fixed-point.md)
    q_k: int = 24                # gains, decoder constants, adaptation steps, the box
    q_f: int = 24                # model constants and Jacobian entries
    q_v: int = 14                # NFU membrane, current, drive and weights (V_TH = 2^q_v)
    q_tr: int = 12               # NFU STDP trace (A_TR = 2^q_tr)
    q_dec: int = 9               # NFU decoder trace (A_DEC = 2^q_dec)
    q_e: int = 6                 # NFU eligibility
    q_r: int = 14                # NFU reward operand
    q_sq: int = 16               # squares of the teacher's gain (the odd read-out size)

    def __post_init__(self):
        for name in ("adapt", "pem_stagger", "evidence_plastic", "pem_evidence",
                     "pem_tie_lag", "scale_det_s"):
            if not isinstance(getattr(self, name), bool):
                raise UserError(f"config field {name} must be true or false, got "
                                f"{getattr(self, name)!r}")
        _check_int(self, "n_state", 1, 16)
        _check_int(self, "n_obs", 1, 16)
        _check_int(self, "ticks", 1, 256)
        if self.ticks & (self.ticks - 1):
            raise UserError(f"config field ticks must be a power of two in [1, 256], got "
                            f"{self.ticks}")
        for name in _SHIFT_FIELDS:
            _check_int(self, name, *SHIFT_RANGE)
        _check_int(self, "k_reward", -15, 15)
        for name in ("q_s", "q_a"):        # det S, adj S of large covariances: a scale 2^-q
            _check_int(self, name, -30, 30)
        for name in ("q_x", "q_p", "q_psi", "q_n", "q_k", "q_f", "q_v", "q_tr", "q_dec",
                     "q_e",
                     "q_r", "q_sq"):
            _check_int(self, name, 0, 30)
        _check_int(self, "n_train", 1, 1_000_000)
        if self.teacher_phase not in TEACHER_PHASES:
            raise UserError(f"config field teacher_phase must be one of "
                            f"{', '.join(TEACHER_PHASES)}, got {self.teacher_phase!r}")
        _check_int(self, "gap_classes", 1, GAP_CLASSES_MAX)
        _check_int(self, "pem_warmup", 0, 1_000_000)
        _check_int(self, "pem_t0", 0, 1_000_000)
        _check_int(self, "k_pem_fall", 0, 16)
        every_max = 2 ** self.k_pem_lambda
        _check_int(self, "pem_every", 1, every_max)
        if self.pem_every & (self.pem_every - 1):
            raise UserError(f"config field pem_every must be a power of two in [1, "
                            f"{every_max}] (2^k_pem_lambda), got {self.pem_every}")
        _check_int(self, "n_settle", 0, self.n_train)
        _check_int(self, "parity_state", -1, self.n_state - 1)
        _check_float(self, "v_th", 1e-6, 1e6)
        _check_float(self, "v_sat", self.v_th, 1e6)
        _check_float(self, "drive_max", 1e-6, self.v_th)
        _check_float(self, "bias_drive", 0.0, self.drive_max)
        _check_float(self, "a_plus", 0.0, 1.0)
        _check_float(self, "a_minus", 0.0, 1.0)
        _check_float(self, "w_min", -1e3, 0.0)
        _check_float(self, "w_max", 0.0, 1e3)
        _check_float(self, "w_init", self.w_min, self.w_max)
        _check_float(self, "w_bias", self.w_min, self.w_max)
        _check_float(self, "pem_step_max", 1e-9, 10.0)
        _check_float(self, "pem_outlier", 1.0, 1e3)
        size = self.n_state * self.n_obs
        for name in ("gain_elements", "odd_elements", "adapted_elements", "measured_elements"):
            _check_indices(self, name, size)
        if self.gain_scale and len(self.gain_scale) != len(self.gain_elements):
            raise UserError(f"config field gain_scale needs one value per gain element "
                            f"({len(self.gain_elements)}), got {len(self.gain_scale)}")
        for name in ("odd_elements", "adapted_elements", "measured_elements"):
            if not set(getattr(self, name)) <= set(self.gain_elements):
                raise UserError(f"config field {name} must be a subset of gain_elements")
        if set(self.measured_elements) & set(self.odd_elements):
            raise UserError("config field measured_elements must not hold an odd element (a "
                            "measured state's own gain is even)")
        if self.odd_elements and self.parity_state < 0:
            raise UserError("config field parity_state must name a state when odd_elements is "
                            "not empty")
        _check_indices(self, "state_inputs", self.n_state)
        if (not isinstance(self.evidence_inputs, tuple)
                or len(set(self.evidence_inputs)) != len(self.evidence_inputs)
                or not set(self.evidence_inputs) <= set(EVIDENCE_KINDS)):
            raise UserError(f"config field evidence_inputs must be distinct kinds of "
                            f"{', '.join(EVIDENCE_KINDS)}, got {self.evidence_inputs!r}")
        _check_float(self, "w_evidence", self.w_min, self.w_max)
        _check_float(self, "lag_prior", 0.0, 64.0)
        if len(self.input_range) != len(self.state_inputs):
            raise UserError(f"config field input_range needs one value per state input "
                            f"({len(self.state_inputs)}), got {len(self.input_range)}")
        for value in self.input_range:
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not 0 < value < 1e12):
                raise UserError(f"config field input_range entries must be numbers in (0, 1e12), "
                                f"got {value!r}")

    @property
    def n_evidence(self) -> int:
        """Evidence input neurons (all observation channels; 0 by default)."""
        return self.n_obs * sum(EVIDENCE_KINDS[k] for k in self.evidence_inputs)

    @property
    def n_inputs(self) -> int:
        """Input neurons: one per coded state component, the evidence inputs, then the
        bias neuron."""
        return len(self.state_inputs) + self.n_evidence + 1

    @property
    def n_outputs(self) -> int:
        """Output neurons: one per gain element that is not structurally zero."""
        return len(self.gain_elements)

    @property
    def neurons(self) -> int:
        """Neuron count for the tables' Neurons column (the paper's: 14 linear/uav, 7 lorenz)."""
        return self.n_inputs + self.n_outputs

    def teacher_end(self, observed) -> int | None:
        """How many steps the teacher phase lasts over a run whose steps are ``observed``
        (True where the step has an observation): the first n_train, or when it counts
        observations (``teacher_phase``) those through the n_train-th observed one; None
        when the run ends first."""
        if self.teacher_phase == "steps":
            return self.n_train if len(observed) >= self.n_train else None
        seen = [step for step, known in enumerate(observed) if known]
        return seen[self.n_train - 1] + 1 if len(seen) >= self.n_train else None

    def with_(self, **changes) -> NetworkConfig:
        """A copy with some fields changed (validated again)."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise UserError(f"unknown config field {name!r}; known fields: "
                                f"{', '.join(sorted(known))}")
        return replace(self, **changes)


def _check_int(cfg, name, lo, hi):
    value = getattr(cfg, name)
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise UserError(f"config field {name} must be an integer in [{lo}, {hi}], got {value!r}")


def _check_float(cfg, name, lo, hi):
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise UserError(f"config field {name} must be a number in [{lo:g}, {hi:g}], got {value!r}")


def _check_indices(cfg, name, size):
    values = getattr(cfg, name)
    if (not isinstance(values, tuple) or len(set(values)) != len(values)
            or any(isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < size
                   for v in values)):
        raise UserError(f"config field {name} must be distinct integers in [0, {size - 1}], "
                        f"got {values!r}")


def config_for(scenario, **overrides) -> NetworkConfig:
    """The network configuration of a scenario: its structure (spikekal.models.structure),
    its data-dependent fixed-point formats and the constants tuned for its model (the
    scenario's ``network``: a model file's [network] table; docs/spikekal.md)."""
    from spikekal.models import structure
    from spikekal.models.fixedpoint import formats

    fields = structure.derive(scenario)
    fields.update(formats.derive(scenario))
    fields.update(scenario.network)
    fields.update(overrides)
    return NetworkConfig(n_state=scenario.n, n_obs=scenario.m, **fields)
