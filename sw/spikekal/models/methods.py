"""The methods compared per scenario: table name -> factory(scenario) -> filter.

Rows in table order. The Kalman rows are called EKF for a nonlinear scenario (lorenz).
``Spike-Kal (fixed point)`` is the golden integer model
(``spikekal.models.fixedpoint.golden``), the filter the firmware computes bit for bit.
``IMM`` is the interacting-multiple-model filter (``spikekal.models.filters.imm``), the
standard classical filter for a manoeuvring target.
The ablation rows are Spike-Kal with parts removed or replaced (docs/spikekal.md):
``teacher only`` is the paper's method (teacher-guided training, no teacher-free
adaptation), ``decoder only`` gives K from the decoder constants without the spiking
network, ``one-multiply`` replaces the network by the best affine function of its
low-passed inputs (fitted on the teacher: the rival the network must beat), ``frozen
teacher`` freezes K at the teacher's final gain. They are float rows: the fixed-point
chain implements the full Spike-Kal only.
"""
from __future__ import annotations

from collections.abc import Callable

from spikekal.models.filters.adaptive import make_adaptive
from spikekal.models.filters.imm import make_imm
from spikekal.models.filters.kalman import make_kf, make_oracle
from spikekal.models.filters.snn_kalman import make_snn_kalman
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.fixedpoint.golden import make_fixed_point

ABLATION_ROWS = {
    "Spike-Kal (teacher only)": "teacher-only",
    "Spike-Kal (decoder only)": "decoder-only",
    "Spike-Kal (one-multiply)": "one-multiply",
    "Spike-Kal (frozen teacher)": "frozen-teacher",
}


def kalman_name(name: str, scenario) -> str:
    """``KF`` -> ``EKF`` (and ``Oracle KF`` -> ``Oracle EKF``) on a nonlinear scenario."""
    return name.replace("KF", "EKF") if scenario.nonlinear and name in ("KF", "Oracle KF") else name


def methods_for(scenario, ablations: bool = True) -> dict[str, Callable]:
    """Every method of ``scenario`` in table order (ablation rows last, if asked for)."""
    rows: dict[str, Callable] = {
        kalman_name("KF", scenario): make_kf,
        kalman_name("Oracle KF", scenario): make_oracle,
        "Adaptive KF": make_adaptive,
        "IMM": make_imm,
        "SNN Kalman": make_snn_kalman,
        "Spike-Kal": make_spikekal,
        "Spike-Kal (fixed point)": make_fixed_point,
    }
    if ablations:
        for name, ablation in ABLATION_ROWS.items():
            rows[name] = _ablated(ablation)
    return rows


def _ablated(ablation: str) -> Callable:
    def factory(scenario):
        return make_spikekal(scenario, ablation=ablation)
    factory.__name__ = f"make_spikekal_{ablation.replace('-', '_')}"
    return factory
