"""The synthesised clock of a design, so that runs can report microseconds without
synthesising.

``measured_clock(design, lanes, device)`` is the best fmax that place and route measured
for the gateware and the flow *as they are now*: a figure belongs to the RTLIL
fingerprint of the design it was measured on (``pnr.fingerprint``) and to the flow that
measured it (``pnr.measurement_flow``: the Yosys script and nextpnr's arguments), and a
figure for other gateware or another flow is never returned. It looks in the user's
cache of ``spikekal synth`` runs first (``$SPIKEKAL_CACHE/timing``, the folder rule of
the Verilator cache), then in the committed table ``fmax_table.json`` beside this module,
which ``python -m spikekal.api.clock [PATH]`` regenerates (every design of ``TABLE`` with
three seeds; about half an hour on a 2-core machine). Working out the current fingerprint means
elaborating the design (seconds), so it is memoised in the cache under a hash of the
package's sources.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from spikekal.files import read_cache_json, user_cache, write_cache_json, write_file

TABLE_PATH = Path(__file__).with_name("fmax_table.json")
# the designs `spikekal run` and `bench run` quote by default (LANES 1), on the parts the
# table covers; other LANES come from the user's own `spikekal synth core --lanes L` runs
TABLE = [(design, lanes, device) for device in ("ecp5-25k", "up5k")
         for design, lanes in (("core", None), ("core+nfu", 1))]
PARTS = ("ecp5-25k", "up5k")     # the parts the table covers


@dataclass(frozen=True)
class Clock:
    """The measured clock of one design on one part (``mhz`` None: not measured for this
    gateware, or it does not fit; ``note`` says which and where the figure came from)."""

    design: str
    lanes: int | None
    device: str
    mhz: float | None
    spread: tuple[float, float] | None
    seeds: int
    source: str
    note: str = ""

    def microseconds(self, cycles: float) -> float | None:
        """``cycles`` at this clock, in microseconds (None without a clock)."""
        return None if self.mhz is None else cycles / self.mhz

    def describe(self) -> str:
        if self.mhz is None:
            return f"{self.device}: {self.note}"
        low, high = self.spread or (self.mhz, self.mhz)
        return (f"{self.device} {self.mhz:.1f} MHz (best of {self.seeds} seeds, "
                f"{low:.1f}-{high:.1f}; {self.source})")


def cache_dir() -> Path:
    """``timing/`` in the user cache folder (``spikekal.files.user_cache``)."""
    return user_cache("timing")


def _kind(design: str, nfu: str | None) -> str | None:
    return None if design == "core" else (nfu or "spikekal")


def _key(design: str, lanes: int | None, device: str, nfu: str | None) -> str:
    return f"{design}-L{lanes or 0}-{_kind(design, nfu) or 'none'}-{device}"


def current_fingerprint(design: str, lanes: int | None, nfu: str | None = "spikekal") -> str:
    """The fingerprint of the design's wrapped RTLIL as the sources are now (memoised)."""
    from spikekal.api.designs import component
    from spikekal.hw import pnr

    return pnr.memoised_fingerprint(
        _key(design, lanes, "", nfu),
        lambda: pnr.wrapped_rtlil(component(design, lanes, _kind(design, nfu) or "spikekal")),
        cache_dir() / "fingerprints.json")


def _entry(report) -> dict:
    """What the table and the cache keep of a ``pnr.TimingReport``."""
    best = report.best
    return {"design": report.design, "lanes": report.lanes, "nfu": report.nfu,
            "device": report.device, "part": report.part, "fingerprint": report.fingerprint,
            "fits": report.fits, "error": report.error, "fmax_mhz": report.fmax_mhz,
            "spread_mhz": report.spread, "seeds": [s.seed for s in report.seeds],
            "fmax_per_seed": [round(s.fmax_mhz, 3) for s in report.seeds],
            "unrouted": report.unrouted,
            "critical_path": None if best is None else
            f"{best.start.name} -> {best.end.name}",
            "resources": report.resources, "utilisation":
                {k: list(v) for k, v in report.utilisation.items()},
            "versions": report.flow.get("versions", {}),
            "measured": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")}


def _cached(key: str, fingerprint: str, flow: dict) -> Path:
    """Where the user cache keeps the figure of design ``key`` for this gateware and flow."""
    from spikekal.hw import pnr

    return cache_dir() / f"{key}-{fingerprint}-{pnr.flow_key(flow)}.json"


def current_flow(device: str) -> dict:
    """The place-and-route flow on ``device`` as the sources have it now."""
    from spikekal.hw import pnr
    from spikekal.hw.devices import DEVICES

    return pnr.measurement_flow(DEVICES[device])


def record(report) -> None:
    """Keep a ``spikekal synth`` result in the user cache, for ``measured_clock``."""
    key = _key(report.design, report.lanes, report.device, report.nfu)
    flow = {name: report.flow[name] for name in ("yosys", "nextpnr")}
    write_cache_json(_cached(key, report.fingerprint, flow), _entry(report))


def table() -> dict[str, dict]:
    """The committed table: key -> entry (empty if the file is missing)."""
    return (read_cache_json(TABLE_PATH) or {}).get("designs", {})


def table_flow(device: str) -> dict | None:
    """The flow the committed table's figures on ``device`` were measured with."""
    return (read_cache_json(TABLE_PATH) or {}).get("flow", {}).get(device)


def _clock(entry: dict, source: str) -> Clock:
    design, lanes, device = entry["design"], entry["lanes"], entry["device"]
    if not entry["fits"]:
        logic = entry["utilisation"].get("logic")
        why = (f"{logic[0]} of {logic[1]} logic cells" if logic
               else entry["error"].splitlines()[0][:120])
        return Clock(design, lanes, device, None, None, 0, source,
                     f"does not fit ({why}; {source})")
    spread = entry["spread_mhz"]
    return Clock(design, lanes, device, entry["fmax_mhz"],
                 tuple(spread) if spread else None, len(entry["seeds"]), source)


def measured_clock(design: str, lanes: int | None, device: str = "ecp5-25k",
          nfu: str | None = "spikekal") -> Clock:
    """The measured clock of ``design`` (``core``, ``core+nfu``, ``nfu``) at ``lanes`` on
    ``device`` for the gateware and the flow as they are now, from the user's synth runs or
    the table."""
    key = _key(design, lanes, device, nfu)
    fingerprint = current_fingerprint(design, lanes, nfu)
    flow = current_flow(device)
    entry = read_cache_json(_cached(key, fingerprint, flow))
    if entry is not None and "measured" in entry:
        return _clock(entry, f"your synth run of {entry['measured']}")
    entry = table().get(key)
    same_flow = table_flow(device) == flow
    if entry is not None and entry["fingerprint"] == fingerprint and same_flow:
        return _clock(entry, f"table of {entry['measured'][:10]}")
    flags = f"--lanes {lanes} " if lanes else ""
    unit = "nfu" if design == "nfu" else "core"
    why = ("not in the table" if entry is None
           else "measured on other gateware" if entry["fingerprint"] != fingerprint
           else "measured with another Yosys script or nextpnr arguments")
    return Clock(design, lanes, device, None, None, 0, "",
                 f"no fmax ({why}; `spikekal synth {unit} {flags}--device {device}` "
                 "measures it)")


def design_of(no_nfu: bool, variant: str) -> str:
    """The design a firmware run needs: the core alone when no NFU instruction runs."""
    return "core" if no_nfu or variant == "kf" else "core+nfu"


def step_lines(cycles_per_step: dict[str, float], design: str, lanes: int | None) -> list[str]:
    """``spikekal run``'s lines: microseconds per step of each phase at the design's
    measured clock on each part of the table."""
    lanes = None if design == "core" else lanes
    lines = [f"  at the synthesised clock of {design}"
             + ("" if lanes is None else f" LANES {lanes}") + ":"]
    for device in PARTS:
        c = measured_clock(design, lanes, device)
        if c.mhz is None:
            lines.append(f"    {c.describe()}")
            continue
        times = ", ".join(f"{name} {c.microseconds(cycles):.1f} us/step"
                          for name, cycles in cycles_per_step.items())
        lines.append(f"    {c.describe()}: {times}")
    return lines


def bench_lines(figures, device: str = "ecp5-25k") -> list[str]:
    """``spikekal bench run``'s table: each scenario's step after the teacher phase in
    microseconds (``figures``: a ``spikekal.api.bench.BenchCosts``), Spike-Kal on core + NFU
    at each LANES, the network in software and the
    KF/EKF on the core alone, each at its own measured clock on ``device``."""
    scenarios = figures.scenarios
    lanes = list(next(iter(scenarios.values())).lanes)
    core = measured_clock("core", None, device)
    nfu = {k: measured_clock("core+nfu", k, device) for k in lanes}
    lines = ["", f"microseconds per step after the teacher phase, each design at its fmax on "
             f"{device} (core {_mhz(core)}, core + NFU "
             + ", ".join(f"L{k} {_mhz(c)}" for k, c in nfu.items()) + ")", "",
             f"{'scenario':<10}" + "".join(f"{'L' + str(k):>8}" for k in lanes)
             + f"{'no NFU':>9}{'KF/EKF':>9}{'vs KF':>7}"]

    def us(c: Clock, cycles: float) -> str:
        t = c.microseconds(cycles)
        return "-" if t is None else f"{t:.1f}"
    for name, row in scenarios.items():
        one = nfu[lanes[0]].microseconds(row.lanes[lanes[0]].cycles)
        kf = core.microseconds(row.kf.cycles)
        ratio = "-" if one is None or kf is None else f"{one / kf:6.2f}x"
        lines.append(f"{name:<10}" + "".join(f"{us(nfu[k], row.lanes[k].cycles):>8}"
                                             for k in lanes)
                     + f"{us(core, row.no_nfu.cycles):>9}{us(core, row.kf.cycles):>9}"
                     f"{ratio:>7}")
    missing = [c for c in (core, *nfu.values()) if c.mhz is None]
    lines += [f"  {c.design}{'' if c.lanes is None else f' L{c.lanes}'}: {c.note}"
              for c in missing]
    return lines


def _mhz(c: Clock) -> str:
    return "-" if c.mhz is None else f"{c.mhz:.1f} MHz"


def regenerate(path: Path = TABLE_PATH, seeds: int = 3, progress=None) -> dict:
    """Place and route every design of ``TABLE`` (or take the user's cached run of the same
    gateware with as many seeds) and write the table to ``path``."""
    from spikekal.hw import pnr
    from spikekal.api.designs import component

    say = progress or (lambda text: None)
    designs = {}
    for design, lanes, device in TABLE:
        nfu = _kind(design, "spikekal")
        key = _key(design, lanes, device, nfu)
        entry = read_cache_json(_cached(key, current_fingerprint(design, lanes, nfu),
                                        current_flow(device)))
        if entry is None or len(entry["seeds"]) + len(entry["unrouted"]) != seeds:
            report = pnr.place_and_route(component(design, lanes, nfu or "spikekal"), device,
                                         seeds=range(1, seeds + 1), name=design, lanes=lanes,
                                         nfu=nfu, progress=say)
            record(report)
            entry = _entry(report)
        designs[key] = entry
        say(f"{design} L{lanes} {device}: {entry['fmax_mhz']} MHz")
    flow = {device: current_flow(device) for device in PARTS}
    data = {"about": "fmax of each design, best of the seeds, measured by "
                     "`python -m spikekal.api.clock` (spikekal.hw.pnr's flow below)",
            "flow": flow,
            "designs": designs}
    write_file(path, json.dumps(data, indent=1, sort_keys=True) + "\n")   # whole or absent
    return data


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("sw/spikekal/api/fmax_table.json")
    regenerate(target, progress=lambda text: print(text, file=sys.stderr, flush=True))
    print(f"wrote {target}")
