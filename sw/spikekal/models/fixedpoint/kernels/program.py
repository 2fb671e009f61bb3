"""The whole program: the variables, then the blocks (init, one step, final) in order,
each part of the filter written by its own class."""
from __future__ import annotations

from numbers import Integral


import numpy as np

from spikekal.errors import UserError
from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.linalg import (negate, sym)
from spikekal.nfu.config import NFUConfig

from spikekal.models.fixedpoint.kernels.adaptation import Adaptation
from spikekal.models.fixedpoint.kernels.formats import quantities, to_fixed
from spikekal.models.fixedpoint.kernels.lowering import lowering_for
from spikekal.models.fixedpoint.kernels.gaps import GapClasses
from spikekal.models.fixedpoint.kernels.teacher import Teacher
from spikekal.models.patterns import covariance_pattern

VARIANTS = ("spikekal", "kf")


def build(scenario, cfg: NetworkConfig, nfu: NFUConfig, variant: str = "spikekal",
          steps: int | None = None) -> ir.IntProgram:
    """The program for ``scenario``'s observations (the first ``steps`` rows; None: all).
    A variant or step count out of range is a UserError naming it."""
    if variant not in VARIANTS:
        raise UserError(f"variant {variant!r}: expected one of {', '.join(VARIANTS)}")
    check_steps(scenario, steps)
    program = ir.IntProgram(quantities=quantities(cfg), config=cfg, nfu=nfu,
                            shape=(scenario.n, scenario.m), variant=variant)
    Kernels(program, scenario, cfg, nfu, variant, lowering_for(scenario.model)).build()
    rows = np.asarray(scenario.obs, dtype=float)[:steps]
    program.obs = [None if np.any(np.isnan(r)) else [to_fixed(v, cfg.q_x, "observation") for v in r]
                   for r in rows]
    program.steps = len(program.obs)
    return program


def check_steps(scenario, steps) -> None:
    """``steps`` is None (every step) or a whole number from 1 to the scenario's steps:
    never a count that slicing would quietly turn into another."""
    total = len(scenario.obs)
    if steps is None:
        return
    if not isinstance(steps, Integral) or isinstance(steps, bool) or not 1 <= int(steps) <= total:
        raise UserError(f"steps={steps!r}: must be a whole number from 1 to {total} (the "
                        f"steps of scenario {scenario.name})")


class Kernels(Teacher, GapClasses, Adaptation):
    """Builds the blocks of one program (init, step, final)."""

    # ---- program ------------------------------------------------------------------------
    def build(self):
        b, n, m = self.b, self.n, self.m
        self.x = b.vector("x", "state", [self.word(v, "state", "x0") for v in self.sc.x0])
        self.t = self.var("t", "integer")
        self.P = self._covariance_state()
        self.K = [[self.var(f"K[{i}][{j}]", "gain") if i * m + j in self.elements else 0.0
                   for j in range(m)] for i in range(n)]
        spike = self.variant == "spikekal"
        if spike:
            self._network_state()
            self._adaptation_state()
        with b.block(self.p.init):
            if spike:
                self._network_init()
            b.profile("start")
        with b.block(self.p.step):
            self._step(spike)
        with b.block(self.p.final):
            b.profile("end")
            if spike:
                self._final()

    def _covariance_state(self):
        """P as variables where its structural pattern is nonzero (symmetric)."""
        pattern = covariance_pattern(self.sc, self.elements)
        P0 = np.asarray(self.sc.P0, dtype=float)
        P = [[0.0] * self.n for _ in range(self.n)]
        for i in range(self.n):
            for j in range(i, self.n):
                if pattern[i, j] != 0:
                    P[i][j] = P[j][i] = self.var(f"P[{i}][{j}]", "covariance",
                                                 self.word(P0[i, j], "covariance", "P0"))
        return P

    # ---- one step ----------------------------------------------------------------------
    def _step(self, spike: bool):
        b, cfg, n, m = self.b, self.cfg, self.n, self.m
        b.mark("step")
        z = [self.var(f"z[{j}]", "state") for j in range(m)]
        missing = self.var("missing", "integer")
        b.load_obs(z, missing)
        self.xh = [self.var(f"xh[{i}]", "state") for i in range(n)]
        training = self.flag("training", self.t, "lt", cfg.n_train) if spike else None
        if training is not None:
            with b.when(training):
                self._teacher_prior()
            with b.otherwise():
                self.model.prior(self, self.x, self.xh)
        else:
            self._teacher_prior()
        observed = self.flag("observed", missing, "eq", 0)
        with b.when(observed):
            e = [self.mat.assign(sym(z[j]) + negate(self.h_row(j, self.xh)),
                                 self.var(f"e[{j}]", "state")) for j in range(m)]
            if training is not None:
                gaps = self._gap_begin()
                self._network_step(training)
                with b.when(training):
                    self._teacher_update(e)
                    self._learn_by_class(gaps)
                    self._adaptation_step(e, learning=False)
                with b.otherwise():
                    self._gap_box_in(gaps)
                    self._apply_network_gain(e)
                    b.mark("adaptation_begin")
                    self._adaptation_step(e, learning=True)
                    b.mark("adaptation_end")
                    self._gap_box_out(gaps)
                self._gap_end(gaps)
            else:
                self._teacher_update(e)
            if cfg.teacher_phase == "observations":
                self._count_step(spike)
        with b.otherwise():
            for i in range(n):
                b.copy(self.x[i], self.xh[i])
            if spike:
                self._carry_sensitivity()
                if cfg.gap_classes > 1:
                    b.add(self.gap, self.gap, 1)
        if cfg.teacher_phase == "steps":
            self._count_step(spike)
        for v in self.x:
            b.emit(v)
        for el in self.elements:
            b.emit(self.K[el // m][el % m])

    def _count_step(self, spike: bool):
        """t += 1 (at every step, or at each observed one: ``teacher_phase``); the teacher
        phase ends when t reaches n_train."""
        b, cfg = self.b, self.cfg
        b.add(self.t, self.t, 1)
        if spike:
            with b.when(self.flag("teacher_ends", self.t, "eq", cfg.n_train)):
                self._set_box()
                if cfg.gap_classes > 1:
                    self._finish_classes()
                b.profile("teacher")
