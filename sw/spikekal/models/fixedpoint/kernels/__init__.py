"""The fixed-point program of Spike-Kal (and of its teacher KF/EKF alone), built from a
scenario's model and the one network configuration.

The program is the float algorithm of ``spikekal.models.filters.spikekal`` step for step, in
the formats of ``NetworkConfig.q_*`` (docs/fixed-point.md): the prior, the network on
the NFU (inject, then per tick ``nfu.tick``, ``nfu.prop`` per layer and, while
learning, ``nfu.elig``), the decoder, the teacher KF/EKF with its Joseph-form
covariance and the inverse of S by its adjugate and one reciprocal, the learning
(LMS on the decoder constants, ``nfu.reward`` per output), and the gated block
Gauss-Newton adaptation. Per step it emits the posterior x and the gain elements; at
the end the weights, the decoder constants and the read-out exponents.
"""
from spikekal.models.fixedpoint.kernels.formats import (ALPHA_RANGE, AMPLITUDE_BITS, alpha_of,
                                                        quantities, to_fixed)
from spikekal.models.fixedpoint.kernels.program import VARIANTS, build, check_steps

__all__ = ["ALPHA_RANGE", "AMPLITUDE_BITS", "VARIANTS", "alpha_of", "build", "check_steps",
           "quantities", "to_fixed"]
