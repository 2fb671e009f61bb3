"""The LANES the NFU gateware tests run at: 1 and 8 (the serial unit and the widest) in
the default suite, 2 and 4 in the slow suite as well, so every LANES is still checked in
CI while the default suite stays short."""
import pytest

LANES = (1, pytest.param(2, marks=pytest.mark.slow), pytest.param(4, marks=pytest.mark.slow), 8)
