"""Every docstring example in the library and the command-line code runs (examples that
need trained models or a live env are marked ``+SKIP`` where they stand)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ("ecl_sim", "ecl_agent", "ecl_baselines", "tools")


def module_names() -> list[str]:
    names = []
    for pkg in PACKAGES:
        names.append(pkg)
        root = importlib.import_module(pkg)
        names += [m.name for m in pkgutil.walk_packages(root.__path__, pkg + ".")]
    return sorted(names)


@pytest.mark.parametrize("name", module_names())
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples fail"
