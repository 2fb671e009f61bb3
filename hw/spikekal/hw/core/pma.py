"""Physical memory attributes: which addresses the core may fetch, load and store.

Like a RISC-V PMA checker the core decides access faults itself, from a ``MemoryMap``
the SoC gives it, so a bus error is known in the execute stage and halts precisely
(and the check costs no combinational round trip through the SoC).
"""
from __future__ import annotations

from dataclasses import dataclass

from amaranth import Value


@dataclass(frozen=True)
class DeviceRegister:
    """A store-only device register: its address and the access sizes (log2 bytes) it takes.

    ``exit``: a store here ends the run (the core halts after it retires).
    """

    addr: int
    sizes: tuple[int, ...]
    exit: bool = False


@dataclass(frozen=True)
class MemoryMap:
    """RAM (fetch, load, store) and device registers (store only); the rest faults."""

    ram_base: int
    ram_size: int
    registers: tuple[DeviceRegister, ...]

    def in_ram(self, addr: Value) -> Value:
        """Whether ``addr`` lies in the RAM: for a power-of-two RAM on a multiple of its
        size, its high bits equal the base's (a LUT tree, where two comparisons are two
        carry chains after the address adder, on the core's critical path)."""
        size, base = self.ram_size, self.ram_base
        if size & (size - 1) == 0 and base % size == 0:
            low = size.bit_length() - 1
            return addr[low:] == base >> low
        return (addr >= base) & (addr < base + size)

    def _register_hit(self, addr: Value, size: Value, exit_only: bool) -> Value:
        hit = 0
        for reg in self.registers:
            if exit_only and not reg.exit:
                continue
            size_ok = 0
            for s in reg.sizes:
                size_ok = size_ok | (size == s)
            hit = hit | ((addr == reg.addr) & size_ok)
        return hit

    def access_ok(self, addr: Value, write: Value, size: Value) -> Value:
        """Whether a load (``write`` 0) or store of ``1 << size`` bytes at ``addr`` is allowed."""
        return self.in_ram(addr) | (write & self._register_hit(addr, size, exit_only=False))

    def is_exit(self, addr: Value, write: Value, size: Value) -> Value:
        """Whether this access is a store to an exit register."""
        return write & self._register_hit(addr, size, exit_only=True)
