"""The options several commands share: the data ``compile`` and ``run`` work on (a named
scenario and seed, or a user's CSV of observations with that scenario's model), and the
NFU's LANES."""
from __future__ import annotations

from spikekal.models.scenarios import NAMES
from spikekal.nfu.config import LANES


def add_data_arguments(parser) -> None:
    """The options ``compile`` and ``run`` share for choosing the data."""
    parser.add_argument("scenario", choices=NAMES,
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


def add_lanes_argument(parser, default: int | None, help: str) -> None:
    """``--lanes``, one of the NFU's LANES."""
    parser.add_argument("--lanes", type=int, choices=LANES, default=default, help=help)


def scenario_from(args):
    """The scenario of the command line, and its name for reports."""
    from spikekal.api import choose_scenario

    scenario = choose_scenario(args.scenario, seed=args.seed, steps=args.steps, obs=args.obs,
                               dt=args.dt, q=args.q, r=args.r)
    what = str(args.obs) if args.obs else f"{args.scenario} seed {scenario.seed}"
    return scenario, what
