"""The hardware figures of an NFU configuration: the machine's cells from Yosys, or its
area and clock from place and route, measured once per netlist and kept in the user
cache.

Default: the cache (stand-ins for Yosys and nextpnr, counting their runs), the settings'
errors. Slow: a small machine synthesised at two weight widths.
"""
import pytest

from spikekal.analysis import hardware
from spikekal.analysis.hardware import HardwareSettings
from spikekal.errors import UserError
from spikekal.nfu.config import NFUConfig

SYNTH = HardwareSettings(measure="synth")


@pytest.fixture
def quick_netlist(monkeypatch, tmp_path):
    """A netlist per configuration (elaborating the machine takes seconds), a fresh cache."""
    monkeypatch.setenv("SPIKEKAL_CACHE", str(tmp_path))
    monkeypatch.setattr(hardware, "_rtlil",
                        lambda nfu, wrapped: f"wire width {nfu.w_bits} \\\\w{int(wrapped)}\n")
    return tmp_path


def test_each_configuration_is_synthesised_once(quick_netlist, monkeypatch):
    from spikekal.hw import synth

    runs = []

    def fake_yosys(rtlil, target, timeout=None):
        runs.append((rtlil, target))
        return {"SB_LUT4": 100 + len(runs), "SB_DFF": 7, "SB_MAC16": 2, "SB_RAM40_4K": 3}

    monkeypatch.setattr(synth, "synthesize", fake_yosys)
    monkeypatch.setattr(hardware, "machine", lambda nfu: nfu)
    monkeypatch.setattr(synth, "rtlil_of", lambda design: f"netlist {design.w_bits}")
    narrow, wide = NFUConfig(w_bits=12), NFUConfig(w_bits=16)
    first = hardware.hardware_figures(narrow, SYNTH)
    assert (first.luts, first.ffs, first.dsps, first.brams) == (101, 7, 2, 3)
    assert first.fmax_mhz is None and "synthesis only" in first.fmax_note
    assert first.flow == "synth ice40" and runs[0][0] == "netlist 12"
    assert hardware.hardware_figures(narrow, SYNTH) == first                # from the cache
    assert hardware.hardware_figures(wide, SYNTH).luts == 102
    xilinx = HardwareSettings(measure="synth", target="xilinx")
    assert hardware.hardware_figures(narrow, xilinx).flow == "synth xilinx"
    assert [target for _, target in runs] == ["ice40", "ice40", "xilinx"]
    assert len(list((quick_netlist / "hardware").glob("core+nfu-*.json"))) == 3
    from spikekal.hw import yosys_flows     # another Yosys script: the figure is measured again
    monkeypatch.setitem(yosys_flows.STANDARD, "ice40", "synth_ice40 -top {top}")
    assert hardware.hardware_figures(narrow, SYNTH).luts == 104 and len(runs) == 4


class FakeReport:
    """What ``pnr.place_and_route`` returns, for a design that fits or not."""

    def __init__(self, lanes, seeds, fits=True):
        self.fits, self.error = fits, "" if fits else "Unable to place cell 'x'"
        self.resources = {"lut4": 2000 * lanes, "ff": 900, "dsp": 4, "bram": 5, "carry": 1}
        self.spread = (40.0 + len(seeds), 50.0 + len(seeds)) if fits else None
        self.part = "LFE5U-25F, CABGA381, speed 6"
        self.flow = {"versions": {"yosys": "0.1", "nextpnr": "0.2"}}


def test_place_and_route_gives_area_and_the_best_seeds_clock_once_per_netlist(
        quick_netlist, monkeypatch):
    from spikekal.hw import pnr

    calls = []

    def fake_pnr(design, device, *, seeds, name, lanes, nfu, progress=None):
        calls.append((design, device, tuple(seeds), lanes, nfu))
        return FakeReport(lanes, tuple(seeds))

    monkeypatch.setattr(pnr, "place_and_route", fake_pnr)
    monkeypatch.setattr(hardware, "machine", lambda nfu: ("machine", nfu.lanes))
    one = HardwareSettings(measure="pnr")
    figures = hardware.hardware_figures(NFUConfig(lanes=2), one)
    assert (figures.luts, figures.ffs, figures.dsps, figures.brams) == (4000, 900, 4, 5.0)
    assert (figures.fmax_mhz, figures.fmax_low_mhz) == (51.0, 41.0)
    assert figures.flow == "pnr ecp5-25k x1" and "LFE5U-25F" in figures.source
    assert calls == [(("machine", 2), "ecp5-25k", (1,), 2, "general")]
    assert hardware.hardware_figures(NFUConfig(lanes=2), one) == figures    # from the cache
    three = HardwareSettings(measure="pnr", seeds=3, device="ecp5-45k")
    assert hardware.hardware_figures(NFUConfig(lanes=2), three).fmax_mhz == 53.0
    assert calls[-1][1:3] == ("ecp5-45k", (1, 2, 3)) and len(calls) == 2


def test_a_machine_that_does_not_fit_is_a_user_error(quick_netlist, monkeypatch):
    from spikekal.hw import pnr

    monkeypatch.setattr(pnr, "place_and_route",
                        lambda design, device, **kw: FakeReport(8, (1,), fits=False))
    monkeypatch.setattr(hardware, "machine", lambda nfu: nfu)
    with pytest.raises(UserError, match="does not fit up5k: Unable to place"):
        hardware.hardware_figures(NFUConfig(lanes=8), HardwareSettings(device="up5k"))


@pytest.mark.parametrize("settings, words", [
    (HardwareSettings(measure="fmax"), "hardware.measure = 'fmax'; allowed: none, synth, pnr"),
    (HardwareSettings(target="ecp5"), "hardware.target = 'ecp5'; allowed: ice40, xilinx"),
    (HardwareSettings(device="ecp5-5k"), "hardware.device = 'ecp5-5k'; allowed: ecp5-12k"),
    (HardwareSettings(seeds=0), "hardware.seeds = 0; allowed: 1..20"),
    (HardwareSettings(measure="none"), "hardware.measure = none: no hardware figures"),
])
def test_bad_settings_are_a_user_error_naming_the_field(settings, words):
    with pytest.raises(UserError, match=words.replace("(", r"\(").replace(".", r"\.")):
        hardware.hardware_figures(NFUConfig(), settings)


@pytest.mark.slow
def test_a_small_machine_synthesised_at_two_weight_widths(tmp_path, monkeypatch, yosys):
    # a 16-neuron NFU: the same flow in a minute, not the default unit's minutes
    monkeypatch.setenv("SPIKEKAL_CACHE", str(tmp_path))
    small = dict(neurons=16, syn_rows=16, layers=1)
    narrow = hardware.hardware_figures(NFUConfig(w_bits=8, **small), SYNTH)
    wide = hardware.hardware_figures(NFUConfig(w_bits=16, **small), SYNTH)
    assert wide.luts > narrow.luts > 2500         # the core alone is about 2,800 LUTs
    assert wide.ffs >= narrow.ffs and narrow.dsps >= 4
    assert "synth_ice40" in narrow.source and narrow.seconds > 0
