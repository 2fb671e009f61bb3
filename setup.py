"""Where the packages of ``spikekal`` live: one namespace package in three folders.

``sw/spikekal``, ``hw/spikekal/hw`` and ``firmware/spikekal/firmware`` are real
directories (docs/architecture.md); pyproject.toml's static tables cannot list
packages found under several roots, so this file does. Metadata is in pyproject.toml.
"""
from setuptools import find_namespace_packages, setup

PACKAGE_DIR = {"spikekal": "sw/spikekal", "spikekal.hw": "hw/spikekal/hw",
               "spikekal.firmware": "firmware/spikekal/firmware"}

packages = [name for root in ("sw", "hw", "firmware")
            for name in find_namespace_packages(root, include=["spikekal", "spikekal.*"],
                                                exclude=["*.__pycache__"])]

setup(
    packages=sorted(set(packages)),
    package_dir=PACKAGE_DIR,
    package_data={"spikekal.firmware": ["**/*.h", "**/*.S", "**/*.s", "**/*.ld", "**/*.c"],
                  "spikekal.api": ["fmax_table.json"], "spikekal.hw.verilator": ["*.cpp"]},
)
