"""The gateware's arithmetic builders (``spikekal.hw.nfu.arith``) against the golden model's
(``spikekal.nfu.arith``), exhaustively at small widths: every input value, every shift
0..7, fixed at elaboration (an int) and at run time (a signal), signed and unsigned."""
import itertools

import pytest
from amaranth import Module, Signal, signed, unsigned
from amaranth.sim import Simulator

from spikekal.hw.nfu import arith
from spikekal.nfu.arith import clamp, leak, rshr


def _values(shape):
    if shape.signed:
        return range(-(1 << (shape.width - 1)), 1 << (shape.width - 1))
    return range(1 << shape.width)


def evaluate(build, shapes):
    """{input values: output} of ``build(*signals)`` for every combination of inputs."""
    m = Module()
    inputs = [Signal(shape, name=f"in{k}") for k, shape in enumerate(shapes)]
    expr = build(*inputs)
    out = Signal(expr.shape())
    m.d.comb += out.eq(expr)
    results = {}

    async def bench(ctx):
        for values in itertools.product(*[_values(s) for s in shapes]):
            for sig, value in zip(inputs, values, strict=True):
                ctx.set(sig, value)
            results[values] = ctx.get(out)
    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()
    return results


SHAPES = [signed(6), unsigned(5), signed(3), unsigned(2)]


@pytest.mark.parametrize("shape", SHAPES, ids=str)
@pytest.mark.parametrize("name, golden", [("leak", leak), ("rshr", rshr)])
def test_shifts_fixed_and_variable_equal_the_golden_model(shape, name, golden):
    build = getattr(arith, name)
    for k in range(8):                                    # k past the width too
        for (x,), y in evaluate(lambda x, k=k: build(x, k), [shape]).items():
            assert y == golden(x, k), (name, shape, x, k)
    for (x, k), y in evaluate(lambda x, k: build(x, k), [shape, unsigned(3)]).items():
        assert y == golden(x, k), (name, shape, x, k, "variable")


@pytest.mark.parametrize("source", [signed(7), unsigned(7), signed(4), unsigned(3)], ids=str)
def test_saturate_is_the_clamp_to_the_field(source):
    for target in (signed(5), unsigned(5), signed(1), unsigned(1), signed(7), unsigned(7)):
        lo, hi = ((-(1 << (target.width - 1)), (1 << (target.width - 1)) - 1) if target.signed
                  else (0, (1 << target.width) - 1))
        for (x,), y in evaluate(lambda x, t=target: arith.saturate(x, t), [source]).items():
            assert y == clamp(x, lo, hi), (source, target, x)


@pytest.mark.parametrize("b_shape", [unsigned(4), signed(4)], ids=str)
def test_minus_subtracts_a_borrow_in_one_adder(b_shape):
    for (a, b, c), y in evaluate(arith.minus, [signed(5), b_shape, unsigned(1)]).items():
        assert y == a - b - c
