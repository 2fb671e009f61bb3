"""Amaranth gateware: the neuromorphic functional unit, the RV32IM core, the SoC."""
