"""The teacher KF/EKF: its prior and covariance prediction, the gain K* = P H^T S^-1 with
S inverted by its adjugate and one reciprocal (m <= 3) or solved by its LDL^T
factorisation with one reciprocal per pivot (m > 3), and the Joseph-form update."""
from __future__ import annotations


import numpy as np

from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.linalg import (Form, Sym, matmul, negate, product,
                                               sym, transpose)

from spikekal.models.fixedpoint.kernels.base import KernelBase

ADJUGATE_OBSERVATIONS = 3       # S of up to this size is inverted by its adjugate


def adjugate(S):
    """(adjugate as forms, determinant form) of a symmetric 2 x 2 matrix of symbols."""
    a, c, d = S[0][0], S[0][1], S[1][1]
    adj = [[sym(d), negate(sym(c))], [negate(sym(c)), sym(a)]]
    return adj, product(a, d) + negate(product(c, c))




class Teacher(KernelBase):
    """The teacher's part of the program."""

    def _teacher_prior(self):
        """The teacher's prior xh = f(x), its transition J (F, or the EKF's Jacobian),
        and P <- J P J^T + Q."""
        self._teacher_predict(self.model.teacher_prior(self, self.x, self.xh))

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
        if m > ADJUGATE_OBSERVATIONS:
            self._gain_ldl(PHt, S)
            return
        if m == 1:
            T, det = PHt, S[0][0]
        else:
            if m == 2:
                adj, det_form = adjugate(S)
            else:
                adj, det_form = self._adjugate3(S)
            adj = mat.matrix(adj, "adjS", "adjugate", symmetric=True)
            if m == 2 and self.cfg.scale_det_s:
                det, T = self._scaled_inverse(det_form, matmul(PHt, adj), S)
            else:
                det = mat(det_form, "detS", "inverse")
                T = mat.matrix(matmul(PHt, adj), "PHt_adjS", "inverse")
        r = self.var("recipS", "reciprocal")
        exponent = self.var("recipS_exp", "integer")
        b.recip(r, exponent, det)
        for i in range(n):
            for j in range(m):
                if isinstance(self.K[i][j], ir.Var) and isinstance(T[i][j], ir.Var):
                    b.dot(self.K[i][j], [(T[i][j], r)], 30 - self.cfg.q_k, shift_var=exponent)

    def _scaled_inverse(self, det_form, T_forms, S):
        """(det S, P H^T adj S) of a 2 x 2 S, both shifted right by the same
        extra = max(0, bitlen S00 + bitlen S11 - 29 - (2 q_p - q_s)), chosen at run time
        (``scale_det_s``): their ratio, the gain, is unchanged, and det S spans the
        ~1e6 of a step after a fix and the 1e17 after a pause of minutes, which no one
        format of 32 bits does. det <= S00 S11 < 2^(bitlen00 + bitlen11) on the product
        format 2 q_p; P H^T adj S is of det's size (P <= S), the 29 leaving it a bit."""
        b, q_s = self.b, self.cfg.q_s
        q_p, q_a = self.p.quantities["covariance"], self.p.quantities["adjugate"]
        bits = [b.bitlen(self.var(f"detS_bits[{i}]", "integer"), S[i][i]) for i in range(2)]
        extra = b.add(self.var("detS_extra", "integer"), bits[0], bits[1])
        b.add(extra, extra, -29 - 2 * q_p + q_s)
        b.clamp(extra, extra, 0, 32)

        def scaled(form, name, shift):
            if form.lin or form.const:
                raise ValueError(f"{name}: a sum of products of variables only")
            terms = [(a, c, s) if s < 0 else (a, c) for a, c, s in form.quad]
            return b.dot(self.var(name, "inverse"), terms, shift, shift_var=extra)

        det = scaled(det_form, "detS", 2 * q_p - q_s)
        T = [[scaled(f, f"PHt_adjS[{i}][{j}]", q_p + q_a - q_s) if not f.empty else 0.0
              for j, f in enumerate(row)] for i, row in enumerate(T_forms)]
        return det, T

    def _gain_ldl(self, PHt, S):
        """K = P H^T S^-1 for m > 3, row by row: S = L D L^T (U = L D in the covariance's
        format, L in the factor quantity, 1/D_j by one reciprocal each), then for each
        row k of K, L y = (P H^T)_k, z = y / D (the gain's format), L^T k = z; K takes its
        structurally nonzero entries."""
        n, m, b, mat = self.n, self.m, self.b, self.mat
        q_l, q_k = self.p.quantities["factor"], self.cfg.q_k
        L: dict = {}
        U: dict = {}
        recip = []
        for j in range(m):
            f = sym(S[j][j])
            for k in range(j):
                f = f + negate(product(U[(j, k)], L[(j, k)]))
            D = mat.assign(f, self.var(f"ldlS_D[{j}]", "covariance"))
            r, e = self.var(f"ldlS_r[{j}]", "reciprocal"), self.var(f"ldlS_e[{j}]", "integer")
            b.recip(r, e, D)
            recip.append((r, e))
            for i in range(j + 1, m):
                f = sym(S[i][j])
                for k in range(j):
                    f = f + negate(product(U[(i, k)], L[(j, k)]))
                U[(i, j)] = mat(f, f"ldlS_U[{i}][{j}]", "covariance")
                L[(i, j)] = b.dot(self.var(f"ldlS_L[{i}][{j}]", "factor"), [(U[(i, j)], r)],
                                  30 - q_l, shift_var=e)
        for row in range(n):
            if not any(isinstance(self.K[row][j], ir.Var) for j in range(m)):
                continue
            y: list = []
            for i in range(m):
                f = sym(PHt[row][i])
                for k in range(i):
                    f = f + negate(product(L[(i, k)], y[k]))
                y.append(mat(f, f"ldlS_y[{row}][{i}]", "covariance"))
            z = [b.dot(self.var(f"ldlS_z[{row}][{i}]", "gain"), [(y[i], r)], 30 - q_k,
                       shift_var=e) if isinstance(y[i], ir.Var) else 0.0
                 for i, (r, e) in enumerate(recip)]
            k_row: list = [0.0] * m
            for i in reversed(range(m)):
                f = sym(z[i])
                for k in range(i + 1, m):
                    f = f + negate(product(L[(k, i)], k_row[k]))
                k_row[i] = mat(f, f"ldlS_k[{row}][{i}]", "gain")
            for j in range(m):
                if isinstance(self.K[row][j], ir.Var):
                    b.copy(self.K[row][j], k_row[j])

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
                                                 f"cofS[{i}][{j}]", "adjugate")
        det = Form()
        for j in range(3):
            det = det + product(cof[0][j], S[0][j])
        return [[sym(cof[i][j]) for j in range(3)] for i in range(3)], det

