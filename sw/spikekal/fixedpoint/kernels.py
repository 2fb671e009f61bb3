"""The fixed-point program of Spike-Kal (and of its teacher KF/EKF alone), built from a
scenario's model and the one network configuration.

The program is the float algorithm of ``spikekal.filters.spikekal`` step for step, in
the formats of ``NetworkConfig.q_*`` (docs/fixed-point.md): the prior, the network on
the NFU (inject, then per tick ``nfu.tick``, ``nfu.prop`` per layer and, while
learning, ``nfu.elig``), the decoder, the teacher KF/EKF with its Joseph-form
covariance and the inverse of S by its adjugate and one reciprocal, the learning
(LMS on the decoder constants, ``nfu.reward`` per output), and the gated block
Gauss-Newton adaptation. Per step it emits the posterior x and the gain elements; at
the end the weights, the decoder constants and the read-out exponents.
"""
from __future__ import annotations

import math
from contextlib import ExitStack, contextmanager

import numpy as np

from spikekal.config import NetworkConfig
from spikekal.cost import KalmanCost
from spikekal.fixedpoint import ir
from spikekal.fixedpoint.builder import Builder
from spikekal.fixedpoint.python import clamp_shift
from spikekal.fixedpoint.linalg import (Form, Materializer, Sym, matmul, negate, product, sym,
                                        times, transpose)
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, index_of
from spikekal.scenarios.models import BETA, LORENZ_A0, LORENZ_B, RHO, SIGMA, TAYLOR_TERMS

VARIANTS = ("spikekal", "kf")
AMPLITUDE_BITS = 7           # A_PLUS = a_plus 2^7 (the NFU's amplitudes are 8 bits)
ALPHA_RANGE = (-12, 8)       # read-out exponents an odd element can take


# the NFU's shift registers: a unit with only these fixed is ``network_nfu(..., "shifts")``
NETWORK_SHIFTS = ("K_V", "K_I", "K_IV", "K_TR", "K_DEC", "K_E", "IN_SHIFT", "E_SHIFT",
                  "LR_SHIFT")


def network_registers(cfg: NetworkConfig, nfu: NFUConfig) -> dict[str, int]:
    """The NFU's scalar configuration registers as the network sets them (by name, in the
    order the firmware writes them)."""
    w_lo, w_hi = nfu.signed_range(nfu.w_bits)
    return {
        "RESET_MODE": 1, "K_V": cfg.k_mem, "K_I": cfg.k_cur, "K_IV": 0, "K_TR": cfg.k_trace,
        "K_DEC": cfg.k_dec, "K_E": cfg.k_elig, "V_TH": 1 << cfg.q_v, "V_RESET": 0,
        "V_REST": 0, "IN_SHIFT": 0, "A_TR": 1 << cfg.q_tr, "A_DEC": 1 << cfg.q_dec,
        "A_PLUS": int(round(cfg.a_plus * (1 << AMPLITUDE_BITS))),
        "A_MINUS": int(round(cfg.a_minus * (1 << AMPLITUDE_BITS))),
        "E_SHIFT": cfg.q_tr + AMPLITUDE_BITS - cfg.q_e,
        "LR_SHIFT": cfg.q_r + cfg.q_e + cfg.k_lr_w - cfg.q_v,
        "W_MIN": max(w_lo, int(round(cfg.w_min * (1 << cfg.q_v)))),
        "W_MAX": min(w_hi, int(round(cfg.w_max * (1 << cfg.q_v))))}


NETWORK_FIXED = ("registers", "shifts")


def network_nfu(cfg: NetworkConfig, lanes: int = 1, nfu: NFUConfig = NFUConfig(),
                fixed: str = "registers") -> NFUConfig:
    """The NFU Spike-Kal runs on: ``nfu`` at ``lanes`` with the registers the network sets
    once and never changes fixed at elaboration (``fixed="registers"``: every scalar
    register of ``network_registers``; ``"shifts"``: its shifts only)."""
    from dataclasses import replace

    registers = network_registers(cfg, nfu)
    names = NETWORK_SHIFTS if fixed == "shifts" else tuple(registers)
    return replace(nfu, lanes=lanes, fixed=tuple((name, registers[name]) for name in names))


def quantities(cfg: NetworkConfig) -> dict[str, int]:
    """Quantity -> fraction bits (the report lines of fixed-point.md)."""
    return {"state": cfg.q_x, "covariance": cfg.q_p, "inverse": cfg.q_s, "gain": cfg.q_k,
            "model": cfg.q_f,
            "psi": cfg.q_psi, "normaliser": cfg.q_n, "nfu.v": cfg.q_v, "nfu.dec": cfg.q_dec,
            "nfu.reward": cfg.q_r, "gain.squares": cfg.q_sq, "reciprocal": 0, "integer": 0}


def build(scenario, cfg: NetworkConfig, nfu: NFUConfig, variant: str = "spikekal",
          steps: int | None = None) -> ir.Program:
    """The program for ``scenario``'s observations (the first ``steps`` rows)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown program variant {variant!r}")
    program = ir.Program(quantities=quantities(cfg))
    _Kernels(program, scenario, cfg, nfu, variant).build()
    rows = np.asarray(scenario.obs, dtype=float)[:steps]
    program.obs = [None if np.any(np.isnan(r)) else [to_fixed(v, cfg.q_x, "observation") for v in r]
                   for r in rows]
    program.steps = len(program.obs)
    return program


def to_fixed(value: float, q: int, what: str) -> int:
    """round(value 2^q) as a 32-bit word, or a ValueError naming ``what``."""
    return ir.check32(int(round(float(value) * 2.0 ** q)), f"{what} {value:g} at {q} fraction bits")


def alpha_of(size: float) -> int:
    """The read-out exponent: the smallest alpha with 2^alpha >= size (size > 0)."""
    return int(math.ceil(math.log2(max(size, 2.0 ** ALPHA_RANGE[0]))))


def adjugate(S):
    """(adjugate as forms, determinant form) of a symmetric 2 x 2 matrix of symbols."""
    a, c, d = S[0][0], S[0][1], S[1][1]
    adj = [[sym(d), negate(sym(c))], [negate(sym(c)), sym(a)]]
    return adj, product(a, d) + negate(product(c, c))


class _Kernels:
    """Builds the blocks of one program (init, step, final)."""

    def __init__(self, program, scenario, cfg, nfu, variant):
        self.p, self.sc, self.cfg, self.nfu, self.variant = program, scenario, cfg, nfu, variant
        self.b = Builder(program)
        self.mat = Materializer(self.b)
        self.n, self.m = scenario.n, scenario.m
        if self.m > 3:
            raise ValueError(f"the fixed-point teacher inverts S by its adjugate: m <= 3, "
                             f"got {self.m}")
        self.lorenz = scenario.nonlinear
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

    def mul_vec(self, A, x) -> list[Form]:
        return [row[0] for row in matmul(A, [[v] for v in x])]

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
        pattern = KalmanCost(self.sc, self.elements).P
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
                self._prior()
        else:
            self._teacher_prior()
        observed = self.flag("observed", missing, "eq", 0)
        with b.when(observed):
            e = [self.mat.assign(sym(z[j]) + negate(self._h_row(j, self.xh)),
                                 self.var(f"e[{j}]", "state")) for j in range(m)]
            if training is not None:
                self._network_step(training)
                with b.when(training):
                    self._teacher_update(e)
                    self._learn()
                    self._adaptation_step(e, learning=False)
                with b.otherwise():
                    self._apply_network_gain(e)
                    b.mark("adaptation_begin")
                    self._adaptation_step(e, learning=True)
                    b.mark("adaptation_end")
            else:
                self._teacher_update(e)
        with b.otherwise():
            for i in range(n):
                b.copy(self.x[i], self.xh[i])
            if spike:
                self._carry_sensitivity()
        b.add(self.t, self.t, 1)
        if spike:
            with b.when(self.flag("teacher_ends", self.t, "eq", cfg.n_train)):
                self._set_box()
                b.profile("teacher")
        for v in self.x:
            b.emit(v)
        for el in self.elements:
            b.emit(self.K[el // m][el % m])

    def _h_row(self, j: int, x) -> Form:
        f = Form()
        for k in range(self.n):
            f = f + product(self.H[j][k], x[k])
        return f

    # ---- the model ---------------------------------------------------------------------
    def _teacher_prior(self):
        """The teacher's transition J (F, or the EKF's Jacobian), xh = F(x) x, and
        P <- J P J^T + Q."""
        if self.lorenz:
            J, F = self._lorenz_jacobian()
        else:
            J = F = [[float(v) for v in row] for row in self.sc.model.F]
        for i, f in enumerate(self.mul_vec(F, self.x)):
            self.mat.assign(f, self.xh[i])
        self._teacher_predict(J)

    def _lorenz_m(self, j: int):
        """M / j = dt A(x) / j as symbols: constants, and -+dt x1 / j as variables."""
        dt = self.sc.model.dt
        x1dt = self.mat(product(self.x[0], dt / j), f"dt_x1_over_{j}", "model")
        M = [[float(LORENZ_A0[r, c]) * dt / j for c in range(3)] for r in range(3)]
        M[1][2] = self.mat(negate(sym(x1dt)), f"neg_dt_x1_over_{j}", "model")
        M[2][1] = x1dt
        return M

    def _prior(self):
        """Spike-Kal's prior f(x): Horner on vectors for Lorenz (v <- x + M v / j), F x
        for a linear model."""
        if not self.lorenz:
            F = [[float(v) for v in row] for row in self.sc.model.F]
            for i, f in enumerate(self.mul_vec(F, self.x)):
                self.mat.assign(f, self.xh[i])
            return
        v = list(self.x)
        for j in range(TAYLOR_TERMS, 0, -1):
            forms = [sym(self.x[r]) + f for r, f in enumerate(self.mul_vec(self._lorenz_m(j), v))]
            v = self.xh if j == 1 else self.mat.vector(forms, f"horner{j}", "state")
            if j == 1:
                for r, f in enumerate(forms):
                    self.mat.assign(f, self.xh[r])

    def _lorenz_jacobian(self):
        """(J, F(x)): F(x) and dF/dx1 by Horner on matrices, J = F + (dF/dx1 x) e1^T."""
        dt = self.sc.model.dt
        eye: list[list[Sym]] = [[1.0 if r == c else 0.0 for c in range(3)] for r in range(3)]
        zero: list[list[Sym]] = [[0.0] * 3 for _ in range(3)]
        G, dG = eye, zero
        for j in range(TAYLOR_TERMS, 0, -1):
            M = self._lorenz_m(j)
            dM = [[float(LORENZ_B[r, c]) * dt / j for c in range(3)] for r in range(3)]
            MG, dMG, MdG = matmul(M, G), matmul(dM, G), matmul(M, dG)
            G = self.mat.matrix([[sym(eye[r][c]) + MG[r][c] for c in range(3)] for r in range(3)],
                                f"G{j}", "model")
            dG = self.mat.matrix([[dMG[r][c] + MdG[r][c] for c in range(3)] for r in range(3)],
                                 f"dG{j}", "model")
        J = [row[:] for row in G]
        for r, f in enumerate(self.mul_vec(dG, self.x)):
            J[r][0] = self.mat(sym(G[r][0]) + f, f"J[{r}][0]", "model")
        return J, G

    # ---- the teacher KF/EKF ------------------------------------------------------------
    def _new_cov(self, i, j):
        if (i, j) not in self._pnew:
            self._pnew[(i, j)] = self.var(f"Pnew[{i}][{j}]", "covariance")
        return self._pnew[(i, j)]

    def _set_cov(self, forms):
        """P <- forms (upper triangle of the structural pattern), through temporaries."""
        for i in range(self.n):
            for j in range(i, self.n):
                if isinstance(self.P[i][j], ir.Var):
                    self.mat.assign(forms[i][j], self._new_cov(i, j))
        for i in range(self.n):
            for j in range(i, self.n):
                if isinstance(self.P[i][j], ir.Var):
                    self.b.copy(self.P[i][j], self._new_cov(i, j))

    def _teacher_predict(self, J):
        JP = self.mat.matrix(matmul(J, self.P), "JP", "covariance")
        JPJ = matmul(JP, transpose(J))
        Q = np.asarray(self.sc.Q, dtype=float)
        self._set_cov([[JPJ[i][j] + sym(float(Q[i, j])) for j in range(self.n)]
                       for i in range(self.n)])

    def _teacher_update(self, e):
        """The teacher's gain K*, its posterior and the Joseph-form covariance update."""
        n, m = self.n, self.m
        PHt = self.mat.matrix(matmul(self.P, transpose(self.H)), "PHt", "covariance")
        R = [[float(v) for v in row] for row in np.asarray(self.sc.R, dtype=float)]
        HPHt = matmul(self.H, PHt)
        S = self.mat.matrix([[HPHt[a][c] + sym(R[a][c]) for c in range(m)] for a in range(m)],
                            "S", "covariance", symmetric=True)
        self._gain(PHt, S)
        for i in range(n):
            f = sym(self.xh[i])
            for j in range(m):
                f = f + product(self.K[i][j], e[j])
            self.mat.assign(f, self.x[i])
        KH = matmul(self.K, self.H)
        A = self.mat.matrix([[sym(1.0 if i == k else 0.0) + negate(KH[i][k]) for k in range(n)]
                             for i in range(n)], "IKH", "gain")
        T = self.mat.matrix(matmul(A, self.P), "T", "covariance")
        TA = matmul(T, transpose(A))
        KR = self.mat.matrix(matmul(self.K, R), "KR", "covariance")
        KRK = matmul(KR, transpose(self.K))
        self._set_cov([[TA[i][j] + KRK[i][j] for j in range(n)] for i in range(n)])

    def _gain(self, PHt, S):
        """K = P H^T adj(S) / det(S), 1/det by one reciprocal: K = T r 2^-(30 + e)."""
        n, m, b, mat = self.n, self.m, self.b, self.mat
        if m == 1:
            T, det = PHt, S[0][0]
        else:
            if m == 2:
                adj, det_form = adjugate(S)
            else:
                adj, det_form = self._adjugate3(S)
            adj = mat.matrix(adj, "adjS", "inverse", symmetric=True)
            det = mat(det_form, "detS", "inverse")
            T = mat.matrix(matmul(PHt, adj), "PHt_adjS", "inverse")
        r = self.var("recipS", "reciprocal")
        exponent = self.var("recipS_exp", "integer")
        b.recip(r, exponent, det)
        for i in range(n):
            for j in range(m):
                if isinstance(self.K[i][j], ir.Var) and isinstance(T[i][j], ir.Var):
                    b.dot(self.K[i][j], [(T[i][j], r)], 30 - self.cfg.q_k, shift_var=exponent)

    def _adjugate3(self, S):
        """Cofactors (materialised) and the determinant of a symmetric 3 x 3 matrix."""
        cof: list[list[Sym]] = [[0.0] * 3 for _ in range(3)]  # every entry is set below
        for i in range(3):
            for j in range(i, 3):
                r = [k for k in range(3) if k != i]
                c = [k for k in range(3) if k != j]
                f = (product(S[r[0]][c[0]], S[r[1]][c[1]])
                     + negate(product(S[r[0]][c[1]], S[r[1]][c[0]])))
                cof[i][j] = cof[j][i] = self.mat(f if (i + j) % 2 == 0 else negate(f),
                                                 f"cofS[{i}][{j}]", "inverse")
        det = Form()
        for j in range(3):
            det = det + product(cof[0][j], S[0][j])
        return [[sym(cof[i][j]) for j in range(3)] for i in range(3)], det

    # ---- the network -------------------------------------------------------------------
    def _network_state(self):
        cfg = self.cfg
        odd = set(cfg.odd_elements)
        self.out_even = [e for e in self.elements if e not in odd]
        self.out_odd = [e for e in self.elements if e in odd]
        self.outputs = self.out_even + self.out_odd            # neuron order: even, then odd
        self.n_in = len(cfg.state_inputs) + 1
        self.bias_neuron = self.n_in - 1
        self.neuron = {el: self.n_in + k for k, el in enumerate(self.outputs)}
        self.c = {el: self.var(f"c[{el}]", "gain") for el in self.outputs}
        self.knet = {el: self.var(f"knet[{el}]", "gain") for el in self.outputs}
        self.dec = {el: self.var(f"dec[{el}]", "nfu.dec") for el in self.outputs}
        sizes = dict(zip(self.elements, cfg.gain_scale or (1.0,) * len(self.elements), strict=True))
        self.neg_alpha = {el: self.var(f"neg_alpha[{el}]", "integer",
                                       0 if el in odd else -alpha_of(sizes[el]))
                          for el in self.outputs}
        self.sumsq = {el: self.var(f"sumsq[{el}]", "gain.squares") for el in self.out_odd}
        self.a_on = self.var("a_on", "integer")
        self.sigma = self.var("sigma", "integer", 1)
        self.lo = {el: self.var(f"box_lo[{el}]", "gain") for el in self.outputs}
        self.hi = {el: self.var(f"box_hi[{el}]", "gain") for el in self.outputs}

    def _parity(self, el):
        return self.sigma if el in self.cfg.odd_elements else 1

    def layers(self):
        """(layer, pre_base, pre_count, post neurons, w_base): even outputs take the state
        inputs and the bias neuron, odd outputs the state inputs alone."""
        layers: list[tuple] = []
        if self.out_even:
            layers.append((len(layers), 0, self.n_in, [self.neuron[e] for e in self.out_even], 0))
        if self.out_odd:
            w_base = self.n_in if self.out_even else 0
            layers.append((len(layers), 0, self.n_in - 1, [self.neuron[e] for e in self.out_odd],
                           w_base))
        return layers

    def _network_init(self):
        """Configure the NFU, write the initial weights and the bias neuron's drive."""
        cfg, b, nfu = self.cfg, self.b, self.nfu
        registers = network_registers(cfg, nfu)
        for name, value in registers.items():
            b.nfu("nfu.cfgw", None, value, imm=index_of(name))
        for layer, pre_base, pre_count, posts, w_base in self.layers():
            base = LAYER_BASE + LAYER_STRIDE * layer
            for k, value in enumerate((pre_base, pre_count, posts[0], len(posts), w_base)):
                b.nfu("nfu.cfgw", None, value, imm=base + k)
            for i in range(pre_count):
                w = cfg.w_bias if i == self.bias_neuron else cfg.w_init
                for col in range(len(posts)):
                    b.nfu("nfu.set.w", None, (w_base + i) * nfu.syn_cols + col,
                          int(round(w * (1 << cfg.q_v))))
        b.nfu("nfu.inject", None, self.bias_neuron, int(round(cfg.bias_drive * (1 << cfg.q_v))))

    def _network_step(self, training):
        """Inject the coded prior, T ticks, the decoder traces and the network's part of K."""
        cfg, b = self.cfg, self.b
        b.mark("network_begin")
        dmax = int(round(cfg.drive_max * (1 << cfg.q_v)))
        for k, c in enumerate(cfg.state_inputs):
            magnitude = b.abs(self.var(f"abs_xh[{c}]", "state"), self.xh[c])
            drive = self.mat(product(magnitude, cfg.drive_max / cfg.input_range[k]),
                             f"drive[{k}]", "nfu.v")
            b.clamp(drive, drive, 0, dmax)
            b.nfu("nfu.inject", None, k, drive)
        if cfg.parity_state >= 0:
            negative = self.flag("x_negative", self.xh[cfg.parity_state], "lt", 0)
            b.select(self.sigma, negative, -1, 1)
        mask = self.var("mask", "integer")
        layers = self.layers()
        for learning in (True, False):        # unrolled twice: with eligibility and without
            with (b.when(training) if learning else b.otherwise()):
                for _ in range(cfg.ticks):
                    b.nfu("nfu.tick", mask, 0, self.n_in + len(self.outputs))
                    for layer, *_ in layers:
                        b.nfu("nfu.prop", None, layer, mask)
                    if learning:
                        for layer, *_ in layers:
                            b.nfu("nfu.elig", None, layer)
        for el in self.outputs:
            b.nfu("nfu.get.dec", self.dec[el], self.neuron[el])
        b.mark("network_end")
        self._network_part()

    def _network_part(self):
        """knet_j = a_j dec_j 2^-k_dec in the gain's format (0 until the slopes are set).
        An even element's read-out exponent never changes, so its shift is a constant."""
        shift = self.cfg.q_dec + self.cfg.k_dec - self.cfg.q_k
        for el in self.outputs:
            terms = [(self.dec[el], self.a_on)]
            if el in self.out_odd:
                self.b.dot(self.knet[el], terms, shift, shift_var=self.neg_alpha[el])
            else:
                fixed = shift + self.p.values[self.neg_alpha[el].index]
                self.b.dot(self.knet[el], terms, clamp_shift(fixed))

    def _apply_network_gain(self, e):
        """After the teacher: K_j = p_j clamp(knet_j + c_j, box), then the posterior."""
        b, m = self.b, self.m
        for el in self.outputs:
            kp = b.add(self.var(f"kp[{el}]", "gain"), self.knet[el], self.c[el])
            K = self.K[el // m][el % m]
            if self._parity(el) == 1:
                b.clamp(K, kp, self.lo[el], self.hi[el])
            else:
                b.clamp(kp, kp, self.lo[el], self.hi[el])
                b.dot(K, [(kp, self._parity(el))])
        for i in range(self.n):
            f = sym(self.xh[i])
            for j in range(m):
                f = f + product(self.K[i][j], e[j])
            self.mat.assign(f, self.x[i])

    def _learn(self):
        """LMS on the decoder constants, the slopes once n_settle is reached, R-STDP from
        the gain error."""
        cfg, b, m = self.cfg, self.b, self.m
        err = {}
        for el in self.outputs:
            err[el] = b.dot(self.var(f"err[{el}]", "gain"),
                            [(self.K[el // m][el % m], self._parity(el)),
                             (self.knet[el], 1, -1), (self.c[el], 1, -1)])
        with b.when(self.flag("settling", self.t, "lt", cfg.n_settle)):
            for el in self.out_even:
                b.dot(self.c[el], [(err[el], 1)], cfg.k_lr_settle, base=self.c[el])
            for el in self.out_odd:
                half = b.scale(self.var(f"k_half[{el}]", "integer"), self.K[el // m][el % m],
                               cfg.q_k - cfg.q_sq // 2)
                b.dot(self.sumsq[el], [(half, half)], 0, base=self.sumsq[el])
        with b.otherwise():
            # the first observed step from n_settle on (a missed frame at n_settle waits)
            with b.when(self.flag("settle_ends", self.a_on, "eq", 0)):
                self._set_slopes()
            for el in self.out_even:
                b.dot(self.c[el], [(err[el], 1)], cfg.k_lr_c, base=self.c[el])
            lo, hi = self.nfu.signed_range(self.nfu.reward_bits)
            for layer, _, _, posts, _ in self.layers():
                for col, neuron in enumerate(posts):
                    el = self.outputs[neuron - self.n_in]
                    reward = b.scale(self.var(f"reward[{el}]", "nfu.reward"), err[el],
                                     cfg.q_k - cfg.q_r - cfg.k_reward)
                    b.clamp(reward, reward, lo, hi)
                    b.nfu("nfu.reward", None, (col << 8) | layer, reward)

    def _set_slopes(self):
        """An odd element's exponent: the smallest alpha with 2^alpha >= 2 RMS(K*), i.e.
        n_settle 4^alpha >= 4 sum K*^2, counted over the thresholds; then the network's
        part, the even constants keeping K unchanged."""
        cfg, b = self.cfg, self.b
        for el in self.out_odd:
            count = self.var(f"alpha_count[{el}]", "integer")
            b.copy(count, 0)
            for alpha in range(*ALPHA_RANGE):
                threshold = cfg.n_settle * 4.0 ** alpha * 2.0 ** cfg.q_sq / 4
                if threshold >= ir.INT32_MAX:
                    break
                above = self.flag(f"alpha_above[{el}][{alpha}]", self.sumsq[el], "gt",
                                  int(threshold))
                b.add(count, count, above)
            b.dot(self.neg_alpha[el], [(count, 1, -1), (-ALPHA_RANGE[0], 1)])
        b.copy(self.a_on, 1)
        self._network_part()
        for el in self.out_even:
            b.sub(self.c[el], self.c[el], self.knet[el])

    def _set_box(self):
        """The box [K*/8, 8 K*] (parity frame; an odd element's starts at 0) around the
        teacher's last gain."""
        cfg, b, m = self.cfg, self.b, self.m
        for el in self.outputs:
            kp = b.dot(self.var(f"box_k[{el}]", "gain"),
                       [(self.K[el // m][el % m], self._parity(el))])
            small = b.scale(self.var(f"box_small[{el}]", "gain"), kp, cfg.k_box)
            big = b.scale(self.var(f"box_big[{el}]", "gain"), kp, -cfg.k_box)
            positive = self.flag(f"box_pos[{el}]", kp, "ge", 0)
            b.select(self.hi[el], positive, big, small)
            if el in cfg.odd_elements:
                b.copy(self.lo[el], 0)
            else:
                b.select(self.lo[el], positive, small, big)

    # ---- the teacher-free adaptation -----------------------------------------------------
    def _adaptation_state(self):
        cfg, n, m = self.cfg, self.n, self.m
        x = np.asarray(self.sc.x0, dtype=float) + 1.0
        # one step carries psi through (I - K H) and then J_s: the structural nonzeros of both
        gain = np.zeros(n * m)
        gain[list(cfg.gain_elements)] = 1.0
        coupling = np.eye(n) + gain.reshape(n, m) @ (np.abs(np.asarray(self.sc.model.H)) > 0)
        reach = (np.abs(self.sc.model.sensitivity_jacobian(x)) > 0).astype(float) @ coupling > 0
        self.adapted = list(cfg.adapted_elements) if cfg.adapt else []
        self.support = {}
        for el in self.adapted:
            s = np.zeros(n, dtype=bool)
            s[el // m] = True
            for _ in range(n + 1):
                s = s | reach[:, s].any(axis=1)
            self.support[el] = [int(i) for i in np.flatnonzero(s)]
        self.psi = {el: {k: self.var(f"psi[{el}][{k}]", "psi") for k in self.support[el]}
                    for el in self.adapted}
        self.identity = {el: self._identity_rows(el) for el in self.adapted}
        self.pending = {el: {k: self.var(f"pending[{el}][{k}]", "psi") for k in self.support[el]}
                        for el in self.adapted if self.identity[el] is None}
        self.blocks = [[el for el in self.adapted if el % m == j] for j in range(m)]
        self.blocks = [block for block in self.blocks if block]
        if any(len(block) > 2 for block in self.blocks):
            raise ValueError("the fixed-point adaptation solves blocks of at most 2 elements")
        self.N = {}
        for block in self.blocks:
            for ia, a in enumerate(block):
                for c in block[ia:]:
                    self.N[(a, c)] = self.N[(c, a)] = self.var(f"N[{a}][{c}]", "normaliser")
        self.var_e = [self.var(f"var_e[{j}]", "covariance") for j in range(m)]
        self.var_init = self.var("var_init", "integer")
        self.pem_steps = self.var("pem_steps", "integer")
        self.pem_phase = self.var("pem_phase", "integer")
        self.g_sum = {el: self.var(f"g_sum[{el}]", "normaliser") for el in self.adapted}
        self.e2_mean = [self.var(f"e2_mean[{j}]", "covariance") for j in range(m)]
        self.var_lim = [self.var(f"var_lim[{j}]", "covariance") for j in range(m)]
        self.phases = self._phases()
        square = cfg.pem_outlier ** 2
        self.outlier_shift = int(round(math.log2(square)))
        if 2.0 ** self.outlier_shift != square:
            raise ValueError(f"pem_outlier^2 = {square:g} must be a power of two in fixed point")

    def _sensitivity_transition(self):
        """J_s as symbols: F (linear), I + dt Jf(x) at the posterior x (Lorenz)."""
        if not self.lorenz:
            return [[float(v) for v in row] for row in self.sc.model.F]
        dt, mat = self.sc.model.dt, self.mat
        x1, x2, x3 = self.x
        dtx1 = mat(product(x1, dt), "js_dt_x1", "model")
        return [[1.0 - dt * SIGMA, dt * SIGMA, 0.0],
                [mat(sym(dt * RHO) + product(x3, -dt), "js_10", "model"), 1.0 - dt,
                 mat(negate(sym(dtx1)), "js_12", "model")],
                [mat(product(x2, dt), "js_20", "model"), dtx1, 1.0 - dt * BETA]]

    def _identity_rows(self, el) -> list[int] | None:
        """The identity rows of J_s on the element's support, when J_s is constant there
        with rows of two kinds: identity rows, and rows with a 1 on the diagonal whose
        other entries fall on identity rows (F of a constant-velocity model), and no H psi
        is a row written before the last (it is read by every row). Then psi <- J_s
        pending is written in place, one Dot per row (``_posterior_sensitivity``); else
        None."""
        if self.lorenz:
            return None
        support = self.support[el]
        J = np.asarray(self.sc.model.F, dtype=float)
        H = np.asarray(self.sc.model.H, dtype=float)
        identity = [i for i in support
                    if J[i][i] == 1.0 and all(J[i][k] == 0.0 for k in support if k != i)]
        if not all(i in identity or (J[i][i] == 1.0 and all(
                J[i][k] == 0.0 or k in identity for k in support if k != i)) for i in support):
            return None
        order = identity + [k for k in support if k not in identity]
        read = {k for j in range(self.m) for k in support if H[j][k] != 0.0}
        return None if read & set(order[:-1]) else identity

    def _h_psi(self, el):
        out = []
        for j in range(self.m):
            f = Form()
            for k in self.support[el]:
                f = f + product(self.H[j][k], self.psi[el][k])
            out.append(self.mat(f, f"Psi[{el}][{j}]", "psi"))
        return out

    def _adaptation_step(self, e, learning: bool):
        """Every step: the outlier test, the gradient summed since the last block step
        (``learning``: after the teacher) and the sensitivities of the posterior. Every
        D-th step (``pem_every``; channel j at phase j mod D with ``pem_stagger``): the
        channel's normaliser block and innovation variance, and (``learning``) its guarded
        block step on the summed gradient."""
        if not self.adapted:
            return
        cfg, b, m = self.cfg, self.b, self.m
        shift_d = cfg.pem_every.bit_length() - 1
        b.add(self.pem_steps, self.pem_steps, 1)
        due = self._due_flags()
        Psi = {el: self._h_psi(el) for el in self.adapted}
        e2_shift = 2 * cfg.q_x - cfg.q_p
        e2, means = [], []
        for j in range(m):
            # e^2 / D; its sum over the D steps is their mean (no headroom spent)
            e2.append(b.dot(self.var(f"e2[{j}]", "covariance"), [(e[j], e[j])], e2_shift + shift_d))
            means.append(b.add(self.e2_mean[j], self.e2_mean[j], e2[j]) if cfg.pem_every > 1
                         else e2[j])
        for phase, channels in self.phases.items():
            with self._when_due(due, phase):
                self._statistics(channels, Psi, means)
        with b.when(self.flag("var_first", self.var_init, "eq", 0)):
            for j in range(m):
                b.dot(self.var_e[j], [(e[j], e[j])], e2_shift)
                self._set_variance_limit(j)
        b.copy(self.var_init, 1)
        if learning:
            with b.when(self.flag("warm", self.pem_steps, "gt", cfg.pem_warmup)):
                with ExitStack() as inliers:
                    for j in range(m):      # e^2 <= outlier^2 var_e, as e^2 / D <= var_lim
                        inliers.enter_context(
                            b.when(self.flag(f"inlier[{j}]", e2[j], "le", self.var_lim[j])))
                    for el in self.adapted:
                        f = sym(self.g_sum[el])
                        for j in range(m):
                            f = f + product(Psi[el][j], e[j])
                        self.mat.assign(f, self.g_sum[el])
                self._block_steps(due)
        self._posterior_sensitivity(e, Psi)

    def _statistics(self, channels, Psi, means):
        """A due phase: the normaliser blocks and innovation variances of its channels,
        with the forgetting of D steps, and their e^2 sums restarted."""
        cfg, b, m = self.cfg, self.b, self.m
        k = cfg.k_pem_lambda - (cfg.pem_every.bit_length() - 1)
        product_shift = 2 * cfg.q_psi - cfg.q_n
        for block in self.blocks:
            if block[0] % m not in channels:
                continue
            for ia, a in enumerate(block):
                for c in block[ia:]:
                    v = self.N[(a, c)]
                    terms = [(Psi[a][j], Psi[c][j]) for j in range(m)
                             if isinstance(Psi[a][j], ir.Var) and isinstance(Psi[c][j], ir.Var)]
                    b.dot(v, terms + [(v, 1 << product_shift, -1)], k + product_shift, base=v)
        for j in channels:
            b.dot(self.var_e[j], [(means[j], 1), (self.var_e[j], 1, -1)], k, base=self.var_e[j])
            self._set_variance_limit(j)
            if cfg.pem_every > 1:
                b.copy(self.e2_mean[j], 0)

    def _set_variance_limit(self, j: int) -> None:
        """var_lim = var_e outlier^2 / D, what e^2 / D is compared with."""
        shift = self.outlier_shift - (self.cfg.pem_every.bit_length() - 1)
        self.b.scale(self.var_lim[j], self.var_e[j], -shift)

    def _phases(self) -> dict[int, list[int]]:
        """Phase -> the channels whose statistics and block step fall on it."""
        cfg = self.cfg
        out: dict[int, list[int]] = {}
        for j in range(self.m):
            out.setdefault(j % cfg.pem_every if cfg.pem_stagger else 0, []).append(j)
        return out

    def _due_flags(self) -> dict[int, ir.Var] | None:
        """Per phase, whether it is due this step (None: every step)."""
        cfg, b = self.cfg, self.b
        if cfg.pem_every == 1:
            return None
        # pem_phase = pem_steps mod D, kept by a counter (the program has no bitwise and)
        b.add(self.pem_phase, self.pem_phase, 1)
        wrap = self.flag("pem_wrap", self.pem_phase, "eq", cfg.pem_every)
        b.select(self.pem_phase, wrap, 0, self.pem_phase)
        return {phase: self.flag(f"pem_due[{phase}]", self.pem_phase, "eq", phase)
                for phase in self.phases}

    @contextmanager
    def _when_due(self, due, phase: int):
        """The operations written inside run when ``phase`` is due."""
        if due is None:
            yield
        else:
            with self.b.when(due[phase]):
                yield

    def _mu_exponent(self):
        """log2(1/mu): k_pem_mu, or the power-of-two 1/t start when pem_t0 > 0."""
        cfg, b = self.cfg, self.b
        if not cfg.pem_t0:
            return cfg.k_pem_mu
        since = b.add(self.var("pem_since", "integer"), self.t, cfg.pem_t0 - cfg.n_train)
        exponent = b.pow2exp(self.var("pem_t_exp", "integer"), since)
        return b.clamp(self.var("pem_mu_exp", "integer"), exponent, 0, cfg.k_pem_mu)

    def _block_steps(self, due):
        """For each due block: d_B = mu adj(N_B + ridge) g_B / det on the gradient summed
        since its last step, the determinant a power of two; each step at most D
        pem_step_max; the constants kept so the applied gain stays in the box."""
        cfg, b = self.cfg, self.b
        mu = self._mu_exponent()
        step_max = self.word(cfg.pem_step_max * cfg.pem_every, "gain", "pem_step_max")
        for phase, channels in self.phases.items():
            with self._when_due(due, phase):
                for block in self.blocks:
                    if block[0] % self.m in channels:
                        self._block_step(block, mu, step_max)
                        for el in block:
                            b.copy(self.g_sum[el], 0)

    def _block_step(self, block, mu, step_max):
        """One block's guarded Gauss-Newton step on its summed gradient."""
        cfg, b, g = self.cfg, self.b, self.g_sum
        tag, size = block[0], len(block)
        trace = Form()
        for el in block:
            trace = trace + sym(self.N[(el, el)])
        ridge = self.mat(trace.scaled(2.0 ** -cfg.k_pem_ridge / size), f"ridge[{tag}]",
                         "normaliser")
        Nr = [[self.N[(a, c)] for c in block] for a in block]
        for i in range(size):
            Nr[i][i] = self.mat(sym(Nr[i][i]) + sym(ridge), f"Nr[{tag}][{i}]", "normaliser")
        if size == 1:
            adj, det = [[sym(1.0)]], Nr[0][0]
        else:
            adj, det_form = adjugate(Nr)
            det = self.mat(det_form, f"detN[{tag}]", "normaliser")
        exponent = b.pow2exp(self.var(f"detN_exp[{tag}]", "integer"), det)
        shift = b.add(self.var(f"step_shift[{tag}]", "integer"), exponent, mu)
        with b.when(self.flag(f"detN_ok[{tag}]", exponent, "gt", ir.POW2_NONE)):
            for i, el in enumerate(block):
                u = Form()
                for c, other in enumerate(block):
                    u = u + times(adj[i][c], g[other])
                # products normaliser x normaliser; size 1: g times 2^q_n
                terms = [(a, c2, s) if s < 0 else (a, c2) for a, c2, s in u.quad]
                terms += [(v, int(round(c2 * 2.0 ** cfg.q_n))) for v, c2 in u.lin]
                d = b.dot(self.var(f"d[{el}]", "gain"), terms, cfg.q_n - cfg.q_k,
                          shift_var=shift)
                b.clamp(d, d, -step_max, step_max)
                b.add(self.c[el], self.c[el], d)
                lo = b.sub(self.var(f"wind_lo[{el}]", "gain"), self.lo[el], self.knet[el])
                hi = b.sub(self.var(f"wind_hi[{el}]", "gain"), self.hi[el], self.knet[el])
                b.clamp(self.c[el], self.c[el], lo, hi)

    def _posterior_sensitivity(self, e, Psi):
        """psi <- J_s pending, pending = psi - K (H psi) + e_j u_i with the gain this step
        used and J_s at the posterior: in place, one Dot per row, where J_s allows it
        (``_identity_rows``); else pending first, then the product with J_s."""
        J = self._sensitivity_transition()
        for el in self.adapted:
            identity = self.identity[el]
            if identity is None:
                for k in self.support[el]:
                    self.mat.assign(self._pending_form(el, k, e, Psi), self.pending[el][k])
                self._carry(el, J, self.pending[el])
                continue
            for k in identity:
                self.mat.assign(self._pending_form(el, k, e, Psi), self.psi[el][k])
            for k in self.support[el]:
                if k not in identity:
                    f = self._pending_form(el, k, e, Psi)
                    for c in identity:
                        f = f + product(J[k][c], self.psi[el][c])
                    self.mat.assign(f, self.psi[el][k])

    def _pending_form(self, el, k, e, Psi) -> Form:
        """Row k of the posterior's sensitivity: psi - K (H psi) + e_j u_i."""
        i0, j0 = divmod(el, self.m)
        f = sym(self.psi[el][k])
        for j in range(self.m):
            f = f + negate(product(self.K[k][j], Psi[el][j]))
        return f + sym(e[j0]) if k == i0 else f

    def _carry_sensitivity(self):
        """A missed frame: the posterior is the prior, so psi <- J_s psi."""
        J = self._sensitivity_transition()
        for el in self.adapted:
            identity, support = self.identity[el], self.support[el]
            if identity is not None:        # identity rows stay; the others read only those
                for k in support:
                    if k not in identity:
                        f = sym(self.psi[el][k])
                        for c in identity:
                            f = f + product(J[k][c], self.psi[el][c])
                        self.mat.assign(f, self.psi[el][k])
                continue
            for k in support:
                self.b.copy(self.pending[el][k], self.psi[el][k])
            self._carry(el, J, self.pending[el])

    def _carry(self, el, J, source):
        """psi[el] = J_s source on the element's support."""
        for i in self.support[el]:
            f = Form()
            for k in self.support[el]:
                f = f + product(J[i][k], source[k])
            self.mat.assign(f, self.psi[el][i])

    # ---- the end -----------------------------------------------------------------------
    def _final(self):
        """Emit the learnt state: every weight of every layer, the decoder constants and
        the read-out exponents (negated)."""
        b, nfu = self.b, self.nfu
        w = self.var("w_read", "nfu.v")
        for _, _, pre_count, posts, w_base in self.layers():
            for i in range(pre_count):
                for col in range(len(posts)):
                    b.nfu("nfu.get.w", w, (w_base + i) * nfu.syn_cols + col)
                    b.emit(w)
        for el in self.outputs:
            b.emit(self.c[el])
            b.emit(self.neg_alpha[el])
