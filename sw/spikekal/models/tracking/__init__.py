"""The tracking front end of a user's track (``spikekal filter``, ``compile --obs``,
``run --obs``): time grid, coordinates, noise and model from the data, gating, the fit
check, divergence (docs/real-tracks.md)."""
