"""What every part of the program shares: the builder, the scenario, the configuration
and the filter's variables (the state, its prior, the covariance and the gain)."""
from __future__ import annotations


import numpy as np

from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.builder import Builder
from spikekal.models.fixedpoint.linalg import (Form, Materializer, matmul, product)
from spikekal.nfu.config import NFUConfig

from spikekal.models.fixedpoint.kernels.formats import to_fixed
from spikekal.models.fixedpoint.kernels.lowering import Lowering


class KernelBase:
    """The program under construction and the variables the parts share."""

    x: list[ir.Var]                 # the posterior state
    xh: list[ir.Var]                # the prior of this step
    t: ir.Var                       # steps so far
    P: list[list]                   # the teacher's covariance (variables where nonzero)
    K: list[list]                   # the applied gain (variables at the gain elements)
    # the network's read-out, which the adaptation moves: per gain element its decoder
    # constant, the network's part and the box around the teacher's last gain
    c: dict[int, ir.Var]
    knet: dict[int, ir.Var]
    lo: dict[int, ir.Var]
    hi: dict[int, ir.Var]

    def __init__(self, program, scenario, cfg: NetworkConfig, nfu: NFUConfig, variant: str,
                 lowering: Lowering):
        self.p, self.sc, self.cfg, self.nfu, self.variant = program, scenario, cfg, nfu, variant
        self.model = lowering
        self.b = Builder(program)
        self.mat = Materializer(self.b)
        self.n, self.m = scenario.n, scenario.m
        self.H = [[float(v) for v in row] for row in np.asarray(scenario.H, dtype=float)]
        self.elements = list(cfg.gain_elements)
        self._pnew: dict = {}

    # ---- helpers -------------------------------------------------------------------------
    def var(self, name, quantity, value=0):
        return self.b.var(name, quantity, value)

    def word(self, value: float, quantity: str, what: str) -> int:
        return to_fixed(value, self.p.quantities[quantity], what)

    def flag(self, name: str, a, relation: str, b) -> ir.Var:
        return self.b.compare(self.var(name, "integer"), a, relation, b)

    def _constant_moved(self, el, step) -> None:
        """The adaptation moved decoder constant ``el`` by ``step`` (before its box);
        with gap classes every class's constant moves alike (``kernels.gaps``)."""

    def mul_vec(self, A, x) -> list[Form]:
        return [row[0] for row in matmul(A, [[v] for v in x])]

    def h_row(self, j: int, x) -> Form:
        f = Form()
        for k in range(self.n):
            f = f + product(self.H[j][k], x[k])
        return f
