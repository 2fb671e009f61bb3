"""The one network configuration of Spike-Kal, shared by the float model, the golden
fixed-point model, the compiler and the gateware generator.

Every decay is a right shift (``x -= x >> k``: time constant about 2^k ticks), every
learning rate is a right shift, every weight and state bound is explicit, so the float
model and the integer model are the same algorithm. Values are in units of the firing
threshold (``v_th``), which the fixed-point formats map to a power of two.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from spikekal.errors import UserError

SHIFT_RANGE = (0, 15)  # a decay or rate shift the 16-bit-shift unit can do
_SHIFT_FIELDS = (
    "k_mem", "k_cur", "k_trace", "k_elig", "k_dec",
    "k_stdp_plus", "k_stdp_minus", "k_lr_w", "k_lr_c", "k_lr_a", "k_reward",
    "k_pem_mu", "k_pem_lambda", "k_pem_ridge",
)


@dataclass(frozen=True)
class NetworkConfig:
    """Dimensions, neuron constants, plasticity and adaptation constants of one network."""

    n_state: int                 # n: state dimension
    n_obs: int                   # m: observation dimension
    ticks: int = 8               # T: SNN ticks per filter step (power of two)
    # neuron dynamics (decay shifts: x -= x >> k every tick)
    k_mem: int = 3               # membrane leak, tau ~ 8 ticks
    k_cur: int = 2               # synaptic current decay, tau ~ 4 ticks
    v_th: float = 1.0            # firing threshold (the unit of every state)
    v_reset: float = 0.0         # membrane value after a spike
    v_sat: float = 8.0           # |membrane| and |current| saturate here
    input_shift: tuple[int, ...] = ()  # per input neuron: drive = |feature| * 2^shift
    drive_max: float = 1.0       # direct-current drive saturates here (x threshold)
    # traces and eligibility (paper eq. 14-16)
    k_trace: int = 2             # pre/post spike traces, tau ~ 4 ticks
    k_elig: int = 6              # eligibility decay per tick, tau ~ 64 ticks (8 steps)
    k_stdp_plus: int = 0         # A+ = 2^-k: potentiation (pre before post)
    k_stdp_minus: int = 1        # A- = 2^-k: depression (post before pre)
    # decoder: leaky integrator d_j of output spikes, rate r_j = d_j 2^-k_dec, K_j = a_j r_j + c_j
    k_dec: int = 4               # decoder decay per tick, tau ~ 16 ticks (2 steps)
    # learning (teacher phase and adaptation)
    k_lr_w: int = 8              # weight learning rate 2^-k (R-STDP)
    k_lr_c: int = 3              # decoder constant LMS rate 2^-k
    k_lr_a: int = 6              # decoder slope LMS rate 2^-k (per unit of r_j)
    k_reward: int = 4            # reward R_j = sat((K*_j - K_j) * 2^k, +-1)
    w_min: float = -0.25         # weight bounds (x threshold per input spike)
    w_max: float = 0.25
    a_max: float = 0.25          # decoder slope bound: |a_j| <= a_max
    w_init: float = 0.03         # initial weight, same for every synapse
    n_train: int = 200           # teacher-guided steps
    n_settle: int = 100          # first teacher steps that train only the decoder constants
    # teacher-free adaptation (recursive prediction-error method)
    adapt: bool = True           # run the teacher-free adaptation after the teacher phase
    k_pem_mu: int = 6            # mu = 2^-k, Gauss-Newton step size
    k_pem_lambda: int = 8        # forgetting factor lambda = 1 - 2^-k of the normaliser
    k_pem_ridge: int = 15        # Levenberg damping 2^-k of the normaliser's mean diagonal
    pem_warmup: int = 64         # steps of sensitivity build-up before the first step
    pem_step_max: float = 0.02   # guard: largest change of one K element per step
    pem_outlier: float = 4.0     # guard: skip steps whose innovation exceeds this many sigma

    def __post_init__(self):
        if not isinstance(self.adapt, bool):
            raise UserError(f"config field adapt must be true or false, got {self.adapt!r}")
        _check_int(self, "n_state", 1, 16)
        _check_int(self, "n_obs", 1, 16)
        _check_int(self, "ticks", 1, 256)
        if self.ticks & (self.ticks - 1):
            raise UserError(f"config field ticks must be a power of two in [1, 256], got {self.ticks}")
        for name in _SHIFT_FIELDS:
            _check_int(self, name, *SHIFT_RANGE)
        _check_int(self, "n_train", 1, 1_000_000)
        _check_int(self, "pem_warmup", 0, 1_000_000)
        _check_int(self, "n_settle", 0, self.n_train)
        _check_float(self, "v_th", 1e-6, 1e6)
        _check_float(self, "v_reset", -abs(self.v_th), self.v_th * (1 - 1e-9))
        _check_float(self, "v_sat", self.v_th, 1e6)
        _check_float(self, "drive_max", 1e-6, self.v_sat)
        _check_float(self, "w_min", -1e3, 0.0)
        _check_float(self, "w_max", 0.0, 1e3)
        _check_float(self, "w_init", self.w_min, self.w_max)
        _check_float(self, "a_max", 0.0, 1e3)
        _check_float(self, "pem_step_max", 1e-9, 10.0)
        _check_float(self, "pem_outlier", 1.0, 1e3)
        if len(self.input_shift) != self.n_inputs:
            raise UserError(
                f"config field input_shift needs one shift per input neuron "
                f"({self.n_inputs} = n_state + n_obs), got {len(self.input_shift)}")
        for s in self.input_shift:
            if not isinstance(s, int) or isinstance(s, bool) or not -16 <= s <= 16:
                raise UserError(f"config field input_shift entries must be integers in [-16, 16], got {s!r}")

    @property
    def n_inputs(self) -> int:
        """Input neurons: one per feature component (dx then dy)."""
        return self.n_state + self.n_obs

    @property
    def n_outputs(self) -> int:
        """Output neurons: one per element of K (row-major)."""
        return self.n_state * self.n_obs

    @property
    def neurons(self) -> int:
        """Neuron count the paper reports (14 for linear/uav, 7 for lorenz)."""
        return self.n_inputs + self.n_outputs

    def with_(self, **changes) -> "NetworkConfig":
        """A copy with some fields changed (validated again)."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise UserError(f"unknown config field {name!r}; known fields: {', '.join(sorted(known))}")
        return replace(self, **changes)


def _check_int(cfg, name, lo, hi):
    value = getattr(cfg, name)
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise UserError(f"config field {name} must be an integer in [{lo}, {hi}], got {value!r}")


def _check_float(cfg, name, lo, hi):
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise UserError(f"config field {name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
