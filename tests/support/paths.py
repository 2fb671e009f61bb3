"""Where the repository's files are, for tests at any depth of the tests tree."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
FIRMWARE = ROOT / "firmware" / "spikekal" / "firmware"
TESTS = ROOT / "tests"
PROGRAMS = TESTS / "programs"
CORPUS = TESTS / "toolchain" / "asm" / "corpus"
EXAMPLES = ROOT / "examples"                     # the model files shipped beside the package
