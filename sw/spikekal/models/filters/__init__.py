"""Filters: the Kalman baselines, the adaptive KF and the spiking filters (SNN Kalman,
Spike-Kal)."""
