"""The teacher-free adaptation: the prediction-error sensitivities, the summed gradient,
the decimated normaliser and innovation-variance statistics, and the guarded block
Gauss-Newton steps on the decoder constants (a block of one or two by its adjugate over
a power-of-two determinant, a larger one by LDL^T with a reciprocal per pivot)."""
from __future__ import annotations

import math
from contextlib import ExitStack, contextmanager

import numpy as np

from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.linalg import (Form, negate, product,
                                               sym, times)

from spikekal.models.fixedpoint.kernels.base import KernelBase
from spikekal.models.fixedpoint.kernels.teacher import adjugate
from spikekal.models.snn.pem import ADJUGATE_BLOCK


class Adaptation(KernelBase):
    """The adaptation's part of the program."""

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

    def _identity_rows(self, el) -> list[int] | None:
        """The identity rows of J_s on the element's support, when J_s is constant there
        with rows of two kinds: identity rows, and rows with a 1 on the diagonal whose
        other entries fall on identity rows (F of a constant-velocity model), and no H psi
        is a row written before the last (it is read by every row). Then psi <- J_s
        pending is written in place, one Dot per row (``_posterior_sensitivity``); else
        None."""
        J = self.model.constant_transition
        if J is None:
            return None
        support = self.support[el]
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
        if size > ADJUGATE_BLOCK:
            with b.when(self.flag(f"ridge_ok[{tag}]", ridge, "gt", 0)):
                for el, d in zip(block, self._ldl_step(block, Nr, ridge, mu), strict=True):
                    self._apply_step(el, d, step_max)
            return
        if size == 1:
            adj, det = [[sym(1.0)]], Nr[0][0]
            extra = None
        else:
            adj = adjugate(Nr)[0]
            det, extra = self._block_determinant(Nr, tag)
        exponent = b.pow2exp(self.var(f"detN_exp[{tag}]", "integer"), det)
        shift = b.add(self.var(f"step_shift[{tag}]", "integer"), exponent, mu)
        if extra is not None:
            b.add(shift, shift, extra)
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
                self._apply_step(el, d, step_max)

    def _block_determinant(self, Nr, tag):
        """(det, extra) of a block of two: det(N + ridge) shifted right by q_n + extra,
        extra = max(0, bitlen(Nr00) + bitlen(Nr11) - 30 - q_n) chosen at run time, so
        that it fits a word (det <= Nr00 Nr11 < 2^(bitlen00 + bitlen11) on the product
        format 2 q_n); only its power of two is used, 2^(pow2exp + extra). The normaliser
        grows as the square of the innovations (a track's 5 s: N ~ 6e6, det ~ 4e13), past
        any fixed format of det; where det fits the normaliser's format extra is 0, the
        determinant as before."""
        b, q_n = self.b, self.cfg.q_n
        _, det_form = adjugate(Nr)
        bits = [b.bitlen(self.var(f"detN_bits[{tag}][{i}]", "integer"), Nr[i][i])
                for i in range(2)]
        extra = b.add(self.var(f"detN_extra[{tag}]", "integer"), bits[0], bits[1])
        b.add(extra, extra, -30 - q_n)
        b.clamp(extra, extra, 0, 32)           # Nr < 2^31: bitlen00 + bitlen11 <= 62
        det = self.var(f"detN[{tag}]", "normaliser")
        terms = [(a, c, s) if s < 0 else (a, c) for a, c, s in det_form.quad]
        if det_form.lin or det_form.const:
            raise ValueError(f"detN[{tag}]: a determinant of variables only")
        b.dot(det, terms, q_n, shift_var=extra)
        return det, extra

    def _apply_step(self, el, d, step_max) -> None:
        """c += d, a step towards a zero gain (against the sign of the box's top) scaled
        by 1 - 2^-k_pem_fall, clamped at +-step_max, then kept so the applied gain stays
        in the box (``_constant_moved``: the gap classes' constants take the same step)."""
        b, k = self.b, self.cfg.k_pem_fall
        if k:
            def fall():
                b.dot(d, [(d, (1 << k) - 1)], k)     # d (1 - 2^-k)
            with b.when(self.flag(f"gain_up[{el}]", self.hi[el], "gt", 0)):
                with b.when(self.flag(f"falls[{el}]", d, "lt", 0)):
                    fall()
            with b.otherwise():
                with b.when(self.flag(f"rises[{el}]", d, "gt", 0)):
                    fall()
        b.clamp(d, d, -step_max, step_max)
        b.add(self.c[el], self.c[el], d)
        lo = b.sub(self.var(f"wind_lo[{el}]", "gain"), self.lo[el], self.knet[el])
        hi = b.sub(self.var(f"wind_hi[{el}]", "gain"), self.hi[el], self.knet[el])
        b.clamp(self.c[el], self.c[el], lo, hi)
        self._constant_moved(el, d)

    def _ldl_step(self, block, Nr, ridge, mu) -> list:
        """mu N^-1 g for a block larger than two (``spikekal.models.snn.pem.ldl_solve``):
        U = L D column by column (normaliser), each pivot D_j at least the ridge and its
        reciprocal r_j 2^-(30 + e_j) by one Recip, L = U r (the factor quantity); then
        L y = g (normaliser), z = y r 2^-mu (gain: the step size folded in), L^T d = z."""
        cfg, b, mat, tag, size = self.cfg, self.b, self.mat, block[0], len(block)
        q_l = self.p.quantities["factor"]
        L: dict = {}
        U: dict = {}
        recip = []
        for j in range(size):
            f = sym(Nr[j][j])
            for k in range(j):
                f = f + negate(product(U[(j, k)], L[(j, k)]))
            D = mat.assign(f, self.var(f"ldl_D[{tag}][{j}]", "normaliser"))
            b.clamp(D, D, ridge, ir.INT32_MAX)
            r, e = self.var(f"ldl_r[{tag}][{j}]", "reciprocal"), \
                self.var(f"ldl_e[{tag}][{j}]", "integer")
            b.recip(r, e, D)
            recip.append((r, b.add(self.var(f"ldl_shift[{tag}][{j}]", "integer"), e, mu)))
            for i in range(j + 1, size):
                f = sym(Nr[i][j])
                for k in range(j):
                    f = f + negate(product(U[(i, k)], L[(j, k)]))
                U[(i, j)] = mat(f, f"ldl_U[{tag}][{i}][{j}]", "normaliser")
                L[(i, j)] = b.dot(self.var(f"ldl_L[{tag}][{i}][{j}]", "factor"),
                                  [(U[(i, j)], r)], 30 - q_l, shift_var=e)
        y: list = []
        for i, el in enumerate(block):
            f = sym(self.g_sum[el])
            for k in range(i):
                f = f + negate(product(L[(i, k)], y[k]))
            y.append(mat(f, f"ldl_y[{tag}][{i}]", "normaliser"))
        z = [b.dot(self.var(f"ldl_z[{tag}][{i}]", "gain"), [(y[i], r)], 30 - cfg.q_k,
                   shift_var=shift) for i, (r, shift) in enumerate(recip)]
        d: list = [None] * size
        for i in reversed(range(size)):
            f = sym(z[i])
            for k in range(i + 1, size):
                f = f + negate(product(L[(k, i)], d[k]))
            d[i] = mat(f, f"d[{block[i]}]", "gain")
        return d

    def _posterior_sensitivity(self, e, Psi):
        """psi <- J_s pending, pending = psi - K (H psi) + e_j u_i with the gain this step
        used and J_s at the posterior: in place, one Dot per row, where J_s allows it
        (``_identity_rows``); else pending first, then the product with J_s."""
        J = self.model.sensitivity_transition(self, self.x)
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
        J = self.model.sensitivity_transition(self, self.x)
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

