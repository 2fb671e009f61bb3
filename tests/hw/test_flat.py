"""``spikekal.hw.flat``: the same field values as ``data.View``, as one slice each."""
import random

import pytest
from amaranth import Module, Signal, Value
from amaranth.lib import data
from amaranth.sim import Simulator

from spikekal.hw.core.execute import Datapath
from spikekal.hw.core.layouts import FetchOut, Unit
from spikekal.hw.flat import flat


def leaves(layout, prefix=()):
    """Every non-struct field path of ``layout``."""
    for name, field in layout:
        if isinstance(field.shape, data.Layout):
            yield from leaves(field.shape, prefix + (name,))
        else:
            yield prefix + (name,)


def get(view, path):
    for name in path:
        view = getattr(view, name)
    return view


def test_flat_fields_read_the_same_values_as_the_view():
    """On random Datapath values (seed 7) every leaf field (down to d.o.x.dec.unit, four
    structs deep) reads the same through ``flat`` as through the view."""
    rng = random.Random(7)
    sig = Signal(Datapath)
    m = Module()
    m.d.comb += Signal().eq(sig.as_value().any())   # the signal must be in the design
    paths = list(leaves(Datapath))
    assert ("o", "x", "dec", "unit") in paths

    async def bench(ctx):
        for _ in range(20):
            ctx.set(sig.as_value(), rng.getrandbits(Datapath.size))
            for path in paths:
                # raw bits: random words hold enum values no member has
                ours, theirs = Value.cast(get(flat(sig), path)), Value.cast(get(sig, path))
                assert ctx.get(ours) == ctx.get(theirs), path

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()


def test_flat_fields_are_single_slices_of_the_signal():
    sig = Signal(FetchOut)
    unit = flat(sig).dec.unit
    assert unit.shape() is Unit
    assert repr(unit.as_value()) == f"(slice (sig sig) {FetchOut['dec'].offset}:" \
                                    f"{FetchOut['dec'].offset + 4})"


def test_flat_refuses_what_is_not_a_struct_signal():
    with pytest.raises(TypeError, match="struct layout"):
        flat(Signal(FetchOut).dec)
    with pytest.raises(AttributeError, match="no field 'nope'"):
        flat(Signal(FetchOut)).nope  # noqa: B018 - the access is what raises
