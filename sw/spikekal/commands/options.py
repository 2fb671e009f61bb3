"""The options several commands share: the data ``compile`` and ``run`` work on (a named
scenario and seed, a model file's seeded run, or a user's CSV of observations with that
scenario's or file's model), the machine's RAM, and the NFU's LANES."""
from __future__ import annotations

from spikekal.models.scenarios import NAMES
from spikekal.nfu.config import LANES


def add_data_arguments(parser) -> None:
    """The options ``compile`` and ``run`` share for choosing the data."""
    parser.add_argument("scenario", nargs="?", choices=NAMES,
                        help="scenario (with --obs: its model, cv for linear/uav); or --model")
    parser.add_argument("--model", metavar="FILE.toml",
                        help="a model file (docs/models.md) instead of a scenario: its seeded "
                             "run, or with --obs its filters on your observations")
    parser.add_argument("--seed", type=int, help="scenario seed (default 0; not with --obs)")
    parser.add_argument("--steps", type=int, help="filter steps (default: the whole run)")
    parser.add_argument("--obs", metavar="FILE.csv",
                        help="your observations instead of the scenario's (spikekal filter's CSV)")
    parser.add_argument("--dt", type=float,
                        help="with --obs or --model: time step in s (default: the t column, "
                             "the model's)")
    parser.add_argument("--q", type=float,
                        help="with --obs or --model: process-noise level the filters assume")
    parser.add_argument("--r", type=float,
                        help="with --obs or --model: observation-noise std the filters assume")
    parser.add_argument("--ram-size", metavar="SIZE",
                        help="the machine's RAM (256K, 1M, ...; default 256K, or the smallest "
                             "power of two that holds a larger firmware)")


def add_lanes_argument(parser, default: int | None, help: str) -> None:
    """``--lanes``, one of the NFU's LANES."""
    parser.add_argument("--lanes", type=int, choices=LANES, default=default, help=help)


def scenario_from(args):
    """The scenario of the command line, and its name for reports."""
    from spikekal.api import choose_scenario

    scenario = choose_scenario(args.scenario, model=args.model, seed=args.seed, steps=args.steps,
                               obs=args.obs, dt=args.dt, q=args.q, r=args.r)
    what = (str(args.obs) if args.obs else f"{args.model or args.scenario} seed {scenario.seed}")
    return scenario, what


def ram_size_from(args) -> int | None:
    """``--ram-size`` in bytes, or None (the compiler's choice)."""
    from spikekal.machine.memory_map import parse_ram_size

    return None if args.ram_size is None else parse_ram_size(args.ram_size)
