"""Spiking building blocks of Spike-Kal in float, following the hardware's arithmetic:
power-of-two decays, shift learning rates, saturating state."""
