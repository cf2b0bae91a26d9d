"""The docstrings' examples run as written (``>>>`` blocks of every module of the package)."""

import doctest
import importlib
import pkgutil

import pytest

import torchrl_fusion

MODULES = sorted(
    info.name
    for info in pkgutil.walk_packages(torchrl_fusion.__path__, "torchrl_fusion.")
    if not info.name.endswith("__main__")
)
WITH_EXAMPLES = [
    name
    for name in MODULES
    if any(test.examples for test in doctest.DocTestFinder().find(importlib.import_module(name)))
]


def test_the_package_has_examples():
    assert len(WITH_EXAMPLES) >= 10, WITH_EXAMPLES


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name):
    result = doctest.testmod(
        importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=True
    )
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (see the output above)"
