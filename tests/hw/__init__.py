"""Tests of the gateware: the NFU, the core and SoC under pysim and Verilator, synthesis."""
