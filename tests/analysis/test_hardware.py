"""The hardware figures of an NFU configuration: the machine's cells from Yosys, measured
once per netlist and kept in the user cache.

Default: the cache (a stand-in for Yosys, counting its runs), the fingerprint. Slow: a
small machine synthesised at two weight widths.
"""
import pytest

from spikekal.analysis import hardware
from spikekal.nfu.config import NFUConfig


def test_the_fingerprint_ignores_source_locations_only():
    a = 'attribute \\src "a.py:1"\nwire width 4 \\x\n'
    b = '  attribute \\src "b.py:99"\nwire width 4 \\x\n'
    c = 'attribute \\src "a.py:1"\nwire width 5 \\x\n'
    assert hardware.fingerprint(a) == hardware.fingerprint(b) != hardware.fingerprint(c)


def test_each_configuration_is_synthesised_once(tmp_path, monkeypatch):
    from spikekal.hw import synth

    monkeypatch.setenv("SPIKEKAL_CACHE", str(tmp_path))
    # a netlist per configuration (elaborating the machine takes seconds), a counted Yosys
    monkeypatch.setattr(hardware, "_rtlil", lambda nfu: f"wire width {nfu.w_bits} \\\\w\n")
    runs = []

    def fake_yosys(rtlil, target, timeout=None):
        runs.append((rtlil, target))
        return {"SB_LUT4": 100 + len(runs), "SB_DFF": 7, "SB_MAC16": 2, "SB_RAM40_4K": 3}

    monkeypatch.setattr(synth, "synthesize", fake_yosys)
    narrow, wide = NFUConfig(w_bits=12), NFUConfig(w_bits=16)
    first = hardware.hardware_figures(narrow)
    assert (first.luts, first.ffs, first.dsps, first.brams) == (101, 7, 2, 3)
    assert first.fmax_mhz is None and "no place and route" in first.fmax_note
    assert hardware.hardware_figures(narrow) == first                    # from the cache
    assert hardware.hardware_figures(wide).luts == 102
    assert hardware.hardware_figures(narrow, "xilinx").target == "xilinx"
    assert [target for _, target in runs] == ["ice40", "ice40", "xilinx"]
    assert len(list((tmp_path / "hardware").glob("core+nfu-*.json"))) == 3


def test_an_unknown_target_is_a_user_error():
    from spikekal.errors import UserError

    with pytest.raises(UserError, match="ice40, xilinx"):
        hardware.hardware_figures(NFUConfig(), "ecp5")


@pytest.mark.slow
def test_a_small_machine_synthesised_at_two_weight_widths(tmp_path, monkeypatch, yosys):
    # a 16-neuron NFU: the same flow in a minute, not the default unit's minutes
    monkeypatch.setenv("SPIKEKAL_CACHE", str(tmp_path))
    small = dict(neurons=16, syn_rows=16, layers=1)
    narrow = hardware.hardware_figures(NFUConfig(w_bits=8, **small))
    wide = hardware.hardware_figures(NFUConfig(w_bits=16, **small))
    assert wide.luts > narrow.luts > 2500         # the core alone is about 2,800 LUTs
    assert wide.ffs >= narrow.ffs and narrow.dsps >= 4
    assert "synth_ice40" in narrow.source and narrow.seconds > 0
