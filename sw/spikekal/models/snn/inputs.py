"""What drives the input neurons of Spike-Kal's network, per step: the coded state
components (in the frame of the model's sign symmetry the push-pull pair of x_c is
|x_c|), scaled by the range the model reaches and saturated below one spike per tick;
and the read-out parity of each output (sign(x_c) for an element odd under the symmetry,
1 otherwise). The network and the one-multiply rival
(``spikekal.models.filters.one_multiply``) both read their inputs here, so the rival
sees exactly what the network sees. The bias neuron's constant drive is the network's own
(``bias_drive``)."""
from __future__ import annotations

import numpy as np

from spikekal.models.config import NetworkConfig


class InputCoder:
    """The direct-current drive of the state input neurons, and the outputs' parities."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        self.components = list(cfg.state_inputs)
        self.scale = cfg.drive_max / np.asarray(cfg.input_range, dtype=float)
        elements = np.array(cfg.gain_elements, dtype=int)
        self.odd = np.isin(elements, cfg.odd_elements)
        self.ones = np.ones(len(elements))

    @property
    def size(self) -> int:
        """Input neurons driven by the coder (all but the bias neuron)."""
        return len(self.components)

    def drives(self, xh: np.ndarray) -> np.ndarray:
        """|x_c| scaled by drive_max / range_c, saturated at drive_max."""
        return np.minimum(np.abs(xh[self.components]) * self.scale, self.cfg.drive_max)

    def parities(self, xh: np.ndarray) -> np.ndarray:
        """p_j: sign(x_parity) (1 at 0) for the odd elements, 1 for the others."""
        if self.odd.any():
            sign = -1.0 if xh[self.cfg.parity_state] < 0 else 1.0
            return np.where(self.odd, sign, 1.0)
        return self.ones
