"""The test suites, as one package: test modules import shared code only from ``tests.support``."""
import pytest

# The helpers' asserts explain a failure as the test modules' own do (before any import).
pytest.register_assert_rewrite("tests.support")
