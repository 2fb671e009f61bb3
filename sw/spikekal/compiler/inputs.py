"""The scenario a firmware is compiled for: a named scenario and seed, or the model of
a scenario with the observations of the user's CSV (read as ``spikekal filter`` reads
it; empty cells are missed frames)."""
from __future__ import annotations

import math
from types import SimpleNamespace

from spikekal.errors import UserError

SCENARIOS = ("linear", "lorenz", "uav")


def add_arguments(parser) -> None:
    """The options ``compile`` and ``run`` share for choosing the data."""
    parser.add_argument("scenario", choices=SCENARIOS + tuple(s + "-step" for s in SCENARIOS),
                        help="scenario (with --obs: its model, cv for linear/uav)")
    parser.add_argument("--seed", type=int, help="scenario seed (default 0; not with --obs)")
    parser.add_argument("--steps", type=int, help="filter steps (default: the whole run)")
    parser.add_argument("--obs", metavar="FILE.csv",
                        help="your observations instead of the scenario's (spikekal filter's CSV)")
    parser.add_argument("--dt", type=float,
                        help="with --obs: time step in s (default: the t column)")
    parser.add_argument("--q", type=float,
                        help="with --obs: process-noise level the filters assume")
    parser.add_argument("--r", type=float,
                        help="with --obs: observation-noise std the filters assume")


def scenario_from(args):
    """The scenario of the command line: (scenario, its name for reports)."""
    if args.steps is not None and args.steps < 1:
        raise UserError(f"--steps must be at least 1, got {args.steps}")
    if args.obs is None:
        for flag in ("dt", "q", "r"):
            if getattr(args, flag) is not None:
                raise UserError(f"--{flag} goes with --obs (a named scenario has its own)")
        from spikekal.scenarios import make
        seed = 0 if args.seed is None else args.seed
        if seed < 0:
            raise UserError(f"--seed must be >= 0, got {seed}")
        scenario = make(args.scenario, seed)
        if args.steps is not None and args.steps > scenario.T:
            raise UserError(f"--steps {args.steps}: scenario {args.scenario} has "
                            f"{scenario.T} steps")
        return scenario, f"{args.scenario} seed {seed}"
    if args.seed is not None:
        raise UserError("--seed goes with a named scenario (--obs gives the data itself)")
    from spikekal.filter_csv import build_scenario, read_csv

    for flag in ("q", "r"):
        value = getattr(args, flag)
        if value is not None and (not math.isfinite(value) or value <= 0):
            raise UserError(f"--{flag} must be a finite noise level > 0, got {value}")
    model = "lorenz" if args.scenario.startswith("lorenz") else "cv"
    header, columns = read_csv(args.obs)
    options = SimpleNamespace(model=model, dt=args.dt, q=args.q, r=args.r)
    scenario = build_scenario(args.obs, header, columns, options)
    if args.steps is not None and args.steps > scenario.T:
        raise UserError(f"--steps {args.steps}: {args.obs} has {scenario.T} rows")
    return scenario, str(args.obs)
