"""The Verilator engine: the SoC as Verilog, compiled by Verilator with a C++ harness.

``export`` makes the Verilog and the harness's generated view of the SoC, ``build``
the cached compiled model, ``model`` runs programs on it (``run_program``, and
``simulate`` for ``spikekal sim --engine verilator``), ``bench`` times it.
"""
