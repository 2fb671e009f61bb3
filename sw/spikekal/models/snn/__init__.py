"""Spiking building blocks of Spike-Kal in float, operation for operation as the NFU
does them (docs/isa.md): power-of-two decays, shift learning rates, saturating state.
The golden fixed-point model is the same sequence in integers."""
