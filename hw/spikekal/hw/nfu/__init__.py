"""The neuromorphic functional unit (NFU) in Amaranth: the Xnfu instructions in gateware.

``NFU(config)`` is the component; ``NFUPort`` its issue/result interface towards the
core. The architecture (banks, lanes, pipeline) is described in docs/hardware.md.
"""
from spikekal.hw.nfu.port import NFUPort
from spikekal.hw.nfu.unit import NFU

__all__ = ["NFU", "NFUPort"]
