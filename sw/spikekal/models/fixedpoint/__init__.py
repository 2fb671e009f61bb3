"""Spike-Kal in integers: the fixed-point program (``ir``), its formats (``formats``),
the kernels that build it (``kernels``) and its execution in Python (``python``)."""
