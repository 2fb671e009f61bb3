"""Struct fields as one slice of their signal each, for Amaranth's simulator.

A ``data.View`` builds a nested field (``o.x.dec.unit``) as a slice of a slice of a
slice, and pysim evaluates every level on the whole wide value at every use: in the
core's execute stage that was a seventh of the simulation time. ``flat(signal)``
reads the same fields as single slices of the signal. The values, and the netlist
after Yosys folds the slices, are the same.
"""
from amaranth.hdl import Shape, ShapeCastable, Signal, Value
from amaranth.lib import data


class FlatView:
    """Read-only fields of a struct ``layout`` at bit ``offset`` of signal ``root``
    (``view.name``; the elements of an array layout as ``view[index]``)."""

    def __init__(self, layout: data.Layout, root: Value, offset: int):
        self._layout, self._root, self._offset = layout, root, offset

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            field = self._layout[name]
        except KeyError:
            raise AttributeError(f"{self._layout!r} has no field {name!r}") from None
        return self._read(field)

    def __getitem__(self, index: int):
        if not isinstance(self._layout, data.ArrayLayout):
            raise TypeError(f"{self._layout!r} is not an array layout")
        return self._read(self._layout[index])

    def _read(self, field):
        """The value of ``field`` (a ``data.Field`` of the layout): one slice of the root."""
        start = self._offset + field.offset
        shape = field.shape
        if isinstance(shape, data.Layout):
            return FlatView(shape, self._root, start)
        value = self._root[start:start + field.width]
        if isinstance(shape, ShapeCastable):
            return shape(value)
        return value.as_signed() if Shape.cast(shape).signed else value


def flat(view) -> FlatView:
    """Field access to the struct signal ``view`` (a ``Signal`` with a struct layout)."""
    root = Value.cast(view)
    if not isinstance(root, Signal) or not isinstance(view.shape(), data.Layout):
        raise TypeError(f"flat() takes a signal with a struct layout, not {view!r}")
    return FlatView(view.shape(), root, 0)
