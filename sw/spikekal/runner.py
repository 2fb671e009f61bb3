"""``spikekal run SCENARIO``: Spike-Kal on the machine, checked bit for bit.

Compile the scenario's Spike-Kal to firmware, run the golden fixed-point model and the
firmware on an engine (the ISS, pysim or Verilator), compare every host-trace word
(each step's x and K, then the learnt weights, decoder constants and exponents), and
report the accuracy (the machine's fixed point beside the float Spike-Kal, the KF/EKF
and the oracle) and the cost (instructions and cycles per step during and after the
teacher phase, CPI, the NFU's share of the cycles, code and data size). A mismatch names
the first divergence and exits 1. ``run_on_machine`` is the same as a function.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from spikekal.errors import UserError

if TYPE_CHECKING:  # imported where used, so that ``spikekal --help`` stays fast
    from spikekal.compiler.firmware import Firmware
    from spikekal.config import NetworkConfig
    from spikekal.golden import GoldenRun
    from spikekal.iss.outcome import Outcome
    from spikekal.scenarios.base import Scenario

HELP = ("run Spike-Kal as firmware on the ISS or the RTL and check it bit for bit against the "
        "golden model")
ENGINES = ("iss", "pysim", "verilator")
CONTEXT_ROWS = 12            # commit-trace rows shown before a divergence
PROGRESS_SECONDS = 10.0      # a slow engine's progress line at most this often


def add_arguments(parser) -> None:
    from spikekal.compiler import inputs

    inputs.add_arguments(parser)
    parser.add_argument("--engine", choices=ENGINES, default="iss",
                        help="iss (default), pysim (the RTL, cycle by cycle) or verilator")
    parser.add_argument("--lanes", type=int, choices=(1, 2, 4, 8), default=1,
                        help="NFU LANES (1, 2, 4, 8): the same results, other cycles")
    parser.add_argument("--no-nfu", action="store_true",
                        help="the network in plain RV32IM instructions (the same results)")
    parser.add_argument("--trace", action="store_true",
                        help="record the commit trace, to show the instructions before a "
                             "divergence")
    parser.add_argument("--out", metavar="DIR", help="write run.json, steps.csv and steps.npz here")
    parser.add_argument("--plot", action="store_true",
                        help="with --out: also the trajectories (PNG)")


@dataclass
class MachineRun:
    """What ``run_on_machine`` found."""

    scenario: Scenario
    cfg: NetworkConfig
    golden: GoldenRun
    firmware: Firmware
    outcome: Outcome
    words: list[int]
    divergence: dict | None
    profile: dict[str, tuple[int, int]]
    costs: dict
    accuracy: dict = field(default_factory=dict)
    rows: list | None = None           # the commit trace (ROW_FIELDS rows), when recorded

    @property
    def equal(self) -> bool:
        return self.divergence is None


def run_on_machine(scenario, *, engine: str = "iss", lanes: int = 1, steps: int | None = None,
                   no_nfu: bool = False, variant: str = "spikekal", trace: bool = False,
                   progress=None) -> MachineRun:
    """Compile, run the golden model and the engine, compare; nothing is printed."""
    from spikekal.compiler.cli import compile_firmware
    from spikekal.fixedpoint.kernels import network_nfu
    from spikekal.golden import run_golden

    say = progress or (lambda text: None)
    started = time.monotonic()
    firmware, cfg = compile_firmware(scenario, steps=steps, no_nfu=no_nfu, variant=variant)
    say(f"compiled {firmware.program.steps} steps: {firmware.sizes()['text']} bytes of code "
        f"({time.monotonic() - started:.1f} s)")
    started = time.monotonic()
    nfu = network_nfu(cfg, lanes)       # the unit the network runs on (docs/hardware.md)
    golden = run_golden(scenario, cfg, nfu, steps=steps, variant=variant)
    say(f"golden model: {len(golden.words)} words ({time.monotonic() - started:.1f} s)")
    started = time.monotonic()
    rows: list[tuple] | None = [] if trace else None
    outcome, words = _engine(engine)(firmware, nfu, rows, _StepCounter(engine, golden.layout, say))
    say(f"{engine}: {outcome.instret} instructions, {outcome.cycles} cycles "
        f"({time.monotonic() - started:.1f} s)")
    if outcome.reason.value != "exit" or outcome.code != 0:
        raise UserError(f"the firmware did not finish on {engine}: {outcome.message()}")
    n_words = len(golden.words)
    expected = [w & 0xFFFFFFFF for w in golden.words]
    divergence = first_divergence(expected, words[:n_words], golden.layout, cfg, rows)
    profile = _profile(words[n_words:])
    return MachineRun(scenario, cfg, golden, firmware, outcome, words, divergence, profile,
                      _costs(profile, golden, cfg, outcome, firmware, no_nfu), rows=rows)


class _StepCounter:
    """Progress of a slow engine: ``host(words)`` after each host-trace write; a line
    every PROGRESS_SECONDS naming the steps done."""

    def __init__(self, engine: str, layout, say):
        self.engine, self.layout, self.say = engine, layout, say
        self.start = self.last = time.monotonic()

    def __call__(self, words) -> None:
        now = time.monotonic()
        if now - self.last >= PROGRESS_SECONDS:
            self.last = now
            done = min(len(words) // self.layout.per_step, self.layout.steps)
            self.say(f"{self.engine}: step {done} of {self.layout.steps} "
                     f"({now - self.start:.0f} s)")


def _engine(name: str):
    """(firmware, nfu config, rows or None, progress) -> (Outcome, host trace words) for
    an engine; pysim, the slow one, reports progress through the host trace."""
    from spikekal.memory_map import DEFAULT_RAM_SIZE

    limit = 2_000_000_000

    def iss(fw, nfu, rows, progress):
        from spikekal.iss import Machine, run
        from spikekal.nfu.golden import NFU

        machine = Machine(DEFAULT_RAM_SIZE, nfu=NFU(nfu))
        machine.load(fw.entry, fw.segments)
        return run(machine, limit, rows), list(machine.host_trace)

    if name == "iss":
        return iss
    if name == "pysim":
        from spikekal.hw.pysim_engine import simulate as pysim

        def on_pysim(fw, nfu, rows, progress):
            return pysim(fw.entry, fw.segments, ram_size=DEFAULT_RAM_SIZE, nfu=nfu,
                         max_insns=limit, trace=rows, host=progress)
        return on_pysim
    from spikekal.hw.verilator.model import simulate as verilator

    def on_verilator(fw, nfu, rows, progress):
        return verilator(fw.entry, fw.segments, ram_size=DEFAULT_RAM_SIZE, nfu=nfu,
                         max_insns=limit, trace=rows)
    return on_verilator


def first_divergence(expected, got, layout, cfg, rows) -> dict | None:
    """The first word the machine wrote differently (or did not write): its step, the
    quantity and index it holds, both values, and the instructions before it."""
    for i in range(max(len(expected), len(got))):
        a = expected[i] if i < len(expected) else None
        b = got[i] if i < len(got) else None
        if a == b:
            continue
        where = describe_word(i, layout, cfg)
        where.update(golden=_signed(a), machine=_signed(b), word=i)
        if rows:
            where["context"] = _context(rows, i)
        return where
    return None


def describe_word(i: int, layout, cfg) -> dict:
    """Which step and quantity host-trace word i holds."""
    per = layout.per_step
    if i < layout.steps * per:
        step, k = divmod(i, per)
        if k < layout.n:
            return {"step": step, "quantity": "x", "index": k, "scale": 2.0 ** -cfg.q_x}
        el = layout.elements[k - layout.n]
        return {"step": step, "quantity": "K", "index": divmod(el, layout.m),
                "scale": 2.0 ** -cfg.q_k}
    end = i - layout.steps * per
    name = layout.final[end] if end < len(layout.final) else "?"
    return {"step": "end", "quantity": name, "index": None, "scale": 1.0}


def _context(rows, i: int) -> list[str]:
    """The commit-trace lines up to the store of host-trace word i."""
    from spikekal.memory_map import HOST_TRACE
    from spikekal.trace import MEM_STORE, format_row

    stores = 0
    for r, row in enumerate(rows):
        if row[4] == MEM_STORE and row[5] == HOST_TRACE:
            if stores == i:
                return [format_row(x) for x in rows[max(0, r - CONTEXT_ROWS):r + 1]]
            stores += 1
    return [format_row(x) for x in rows[-CONTEXT_ROWS:]]


def _signed(v):
    if v is None:
        return None
    return v - (1 << 32) if v >> 31 else v


def _profile(words) -> dict[str, tuple[int, int]]:
    """(cycle, instret) at the end of init, of the teacher phase and of the steps."""
    from spikekal.compiler.codegen import PROFILE_TAGS

    out = {}
    for k, tag in enumerate(PROFILE_TAGS):
        pair = words[2 * k:2 * k + 2]
        out[tag] = tuple(pair) if len(pair) == 2 else (0, 0)
    return out


def _costs(profile, golden, cfg, outcome, firmware, no_nfu) -> dict:
    """Per-step instructions and cycles per phase, CPI, NFU share, code and data size."""
    steps = golden.layout.steps
    start, teacher, end = profile["start"], profile["teacher"], profile["end"]
    phases = {}
    trained = steps > cfg.n_train
    spans = {"teacher phase": (start, teacher if trained else end, min(steps, cfg.n_train)),
             "after training": (teacher, end, steps - cfg.n_train)}
    for name, (a, b, count) in spans.items():
        if count <= 0 or (name == "after training" and not trained):
            continue
        phases[name] = {"steps": count, "cycles_per_step": (b[0] - a[0]) / count,
                        "instructions_per_step": (b[1] - a[1]) / count}
    nfu_cycles = 0 if no_nfu else sum(ops + latency for ops, latency in golden.nfu.values())
    sizes = firmware.sizes()
    return {"phases": phases, "cycles": outcome.cycles, "instructions": outcome.instret,
            "cpi": outcome.cycles / max(outcome.instret, 1),
            "nfu_share": nfu_cycles / max(outcome.cycles, 1),
            "code_bytes": sizes["text"], "data_bytes": sizes["data"]}


def accuracy(scenario, run: MachineRun, steps: int) -> dict:
    """Per method, the MSE of the reported states over the run's steps (empty without
    ground truth): the machine, the float Spike-Kal, the KF/EKF, the oracle."""
    if scenario.truth is None:
        return {}
    from dataclasses import replace

    from spikekal.filters.base import run as run_filter
    from spikekal.filters.kalman import make_kf, make_oracle
    from spikekal.filters.spikekal import make_spikekal
    from spikekal.golden import decode

    cut = scenario if steps == scenario.T else replace(
        scenario, obs=scenario.obs[:steps], truth=scenario.truth[:steps],
        Q_true=scenario.Q_true[:steps], R_true=scenario.R_true[:steps])
    x_machine, _, _ = decode(run.words, run.golden.layout, run.cfg)
    idx = list(scenario.reported)
    truth = cut.truth[:, idx]
    table = {"Spike-Kal (fixed point, machine)": x_machine[:, idx]}
    kalman = "EKF" if scenario.nonlinear else "KF"
    for name, factory in (("Spike-Kal (float)", make_spikekal), (kalman, make_kf),
                          (f"Oracle {kalman}", make_oracle)):
        table[name] = run_filter(factory(cut), cut)[0][:, idx]
    return {name: np.mean((est - truth) ** 2, axis=0).tolist() for name, est in table.items()}


def run(args) -> int:
    from spikekal.compiler import inputs
    from spikekal.files import check_folder

    if args.plot and not args.out:
        raise UserError("--plot needs --out DIR (the figures are written there)")
    if args.out:
        check_folder("--out", args.out)
    if args.plot:
        from spikekal import plots
        plots.pyplot()
    scenario, what = inputs.scenario_from(args)
    steps = args.steps or scenario.T
    say = _Progress(f"run {what}")
    result = run_on_machine(scenario, engine=args.engine, lanes=args.lanes, steps=args.steps,
                            no_nfu=args.no_nfu, trace=args.trace, progress=say)
    say.done()
    result.accuracy = accuracy(scenario, result, steps)
    print(report(result, what, args.engine, args.lanes, args.no_nfu), flush=True)
    if args.out:
        _write(args.out, result, args.plot)
    return 0 if result.equal else 1


class _Progress:
    """One status line per stage on stderr."""

    def __init__(self, title: str):
        self.title, self.start = title, time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"{self.title}: {text}", file=sys.stderr, flush=True)

    def done(self) -> None:
        self(f"done in {time.monotonic() - self.start:.1f} s")


def report(result: MachineRun, what: str, engine: str, lanes: int, no_nfu: bool) -> str:
    """The tables ``spikekal run`` prints."""
    from spikekal.hw import fmax

    g, costs = result.golden, result.costs
    lines = [f"== Spike-Kal on the machine: {what}, {g.layout.steps} steps, engine {engine}, "
             f"LANES {lanes}{', network in software' if no_nfu else ''} =="]
    if result.equal:
        lines.append(f"bit for bit: the machine's {len(g.words)} host-trace words (x and K of "
                     "every step, then the learnt state) equal the golden model's")
    else:
        d = result.divergence
        assert d is not None, "a run that differs has its first divergence"

        def value(v):
            return "missing" if v is None else f"{v} ({v * d['scale']:.6g})"
        index = d["index"]
        index = ("" if index is None else "".join(f"[{i}]" for i in index)
                 if isinstance(index, tuple) else f"[{index}]")
        lines.append(f"MISMATCH at word {d['word']}: step {d['step']}, {d['quantity']}{index}: "
                     f"golden {value(d['golden'])}, "
                     f"machine {value(d['machine'])}")
        lines += ["  " + row for row in d.get("context", [])]
    if result.accuracy:
        states = result.scenario.reported_names
        lines += ["", f"{'MSE over the run':34s}" + "".join(f"{s:>12s}" for s in states)]
        lines += [f"{name:34s}" + "".join(f"{v:12.4f}" for v in mse)
                  for name, mse in result.accuracy.items()]
    lines += ["", "Cost (cycles from the engine's counters):"]
    for name, phase in costs["phases"].items():
        lines.append(f"  {name:16s} {phase['instructions_per_step']:9.0f} instructions/step "
                     f"{phase['cycles_per_step']:9.0f} cycles/step  ({phase['steps']} steps)")
    lines.append(f"  CPI {costs['cpi']:.2f}, NFU {100 * costs['nfu_share']:.1f} % of the cycles, "
                 f"code {costs['code_bytes']} bytes, data {costs['data_bytes']} bytes")
    lines += fmax.step_lines({name: phase["cycles_per_step"] for name, phase
                              in costs["phases"].items()}, fmax.design_of(no_nfu, "spikekal"),
                             lanes)
    if g.saturations:
        lines.append("  saturations: "
                     + ", ".join(f"{q} {n}" for q, n in sorted(g.saturations.items())))
    return "\n".join(lines)


def _write(folder: str, result: MachineRun, plot: bool) -> None:
    """run.json (summary), steps.csv and steps.npz (per step x and K of the machine)."""
    from pathlib import Path

    from spikekal.files import write_file
    from spikekal.golden import decode

    x, K, final = decode(result.words, result.golden.layout, result.cfg)
    out = Path(folder)
    summary = {"scenario": result.scenario.name, "steps": result.golden.layout.steps,
               "equal": result.equal, "divergence": result.divergence,
               "accuracy": result.accuracy, "costs": result.costs,
               "saturations": result.golden.saturations, "final": final}
    write_file(out / "run.json", json.dumps(summary, indent=2, default=str) + "\n")
    n, m = result.scenario.n, result.scenario.m
    names = ([f"x_{s}" for s in result.scenario.state_names]
             + [f"K_{i}_{j}" for i in range(n) for j in range(m)])
    table = np.hstack([x, K.reshape(len(K), -1)])
    text = "step," + ",".join(names) + "\n" + "".join(
        f"{t}," + ",".join(f"{v:.9g}" for v in row) + "\n" for t, row in enumerate(table))
    write_file(out / "steps.csv", text)
    import io
    buffer = io.BytesIO()
    np.savez(buffer, x=x, K=K, words=np.asarray(result.words, dtype=np.uint32))
    write_file(out / "steps.npz", buffer.getvalue())
    print(f"wrote {out / 'run.json'}, {out / 'steps.csv'}, {out / 'steps.npz'}")
    if plot:
        from spikekal import plots
        path = plots.machine_figure(out, result.scenario, x, result.golden)
        print(f"wrote {path}")
