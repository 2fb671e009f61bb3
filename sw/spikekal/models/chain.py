"""A family of coupled linear models for the cost study: a chain of n/2 unit masses
between two walls, each joined to its neighbours by springs of stiffness k and damped
by c, observed at its two end masses (one mass: at that mass), n = 2, 4, ..., 16.

State order: the positions p_1..p_N, then the velocities v_1..v_N. The filters' (and
the truth's) transition is the symplectic Euler step, positions first: p' = p + dt v,
v' = v + dt (K p' - c v) with K the chain's stiffness matrix (tridiagonal), so
F = [[I, dt I], [dt K, I + dt^2 K - dt c I]] (banded: 2 + 6 entries a row); each mass
takes white-noise acceleration of intensity q, each observation noise of std r. The
covariance of the whole chain couples (P is dense), unlike the decoupled axes of the
constant-velocity models. ``chain_text(n)`` is the model file (examples/chain8.toml and
chain16.toml are two of them).
"""
from __future__ import annotations

SIZES = tuple(range(2, 17, 2))       # the family's state dimensions


def chain_text(n: int) -> str:
    """The model file of the chain with n states (n/2 masses)."""
    if n not in SIZES:
        raise ValueError(f"a chain has an even number of states in [2, 16], got {n}")
    N = n // 2
    observed = [0, N - 1] if N > 1 else [0]
    p = [f"p{i + 1}" for i in range(N)]
    v = [f"v{i + 1}" for i in range(N)]

    F = [["0"] * n for _ in range(n)]
    for i in range(N):
        F[i][i], F[i][N + i] = "1", "dt"
        F[N + i][i], F[N + i][N + i] = "-2 * dt * k", "1 - 2 * dt ** 2 * k - dt * c"
        for j in (i - 1, i + 1):
            if 0 <= j < N:
                F[N + i][j], F[N + i][N + j] = "dt * k", "dt ** 2 * k"
    Q = [["0"] * n for _ in range(n)]
    for i in range(N):
        Q[i][i] = "q ** 2 * dt ** 3 / 3"
        Q[i][N + i] = Q[N + i][i] = "q ** 2 * dt ** 2 / 2"
        Q[N + i][N + i] = "q ** 2 * dt"
    H = [["1" if c == o else "0" for c in range(n)] for o in observed]

    def matrix(rows) -> str:
        body = ",\n     ".join("[" + ", ".join(_cell(c) for c in row) + "]" for row in rows)
        return f"[{body}]"

    where = "its two end masses" if N > 1 else "its mass"
    lines = [
        f"# A chain of {N} mass{'es' if N > 1 else ''} and springs between two walls, "
        f"observed at {where}:",
        "# a coupled linear model (spikekal.models.chain writes this file).",
        f'name = "chain{n}"',
        f'description = "a chain of {N} masses and springs, {len(observed)} observed"',
        "",
        "[constants]",
        "k = 4.0             # spring stiffness over mass, 1/s^2",
        "c = 0.1             # damping over mass, 1/s",
        "q = 0.5             # white-noise acceleration intensity per mass, (m/s^2)/sqrt(Hz)",
        "r = 0.05            # position noise std, m",
        "",
        "[model]",
        f"states = {_strings(p + v)}",
        f"observations = {_strings(['y' + str(o + 1) for o in observed])}",
        "dt = 0.01",
        "# symplectic Euler, positions first: p' = p + dt v, v' = v + dt (K p' - c v)",
        f"F = {matrix(F)}",
        f"H = {matrix(H)}",
        f"Q = {matrix(Q)}",
        f"R = {{ diagonal = {_strings(['r ** 2'] * len(observed))} }}",
        f"x0 = [{', '.join(['0'] * n)}]",
        f"P0 = {{ diagonal = {_strings(['0.2 ** 2'] * n)} }}",
        "",
        "[simulation]",
        "steps = 2000",
        "q_mismatch = 0.3",
        "r_mismatch = 3.0",
        "burn_in = 300",
        "",
        "[network]",
        "n_train = 800       # the teacher's gain is within 5 % of its last by step 634 (chain16)",
        "",
    ]
    return "\n".join(lines)


def _strings(items) -> str:
    return "[" + ", ".join(f'"{item}"' for item in items) + "]"


def _cell(text: str) -> str:
    return text if text in ("0", "1") else f'"{text}"'


def chain_model(n: int):
    """The ModelFile of the chain with n states."""
    from spikekal.models.modelfile.reader import parse_model

    return parse_model(chain_text(n), f"chain{n}.toml")
