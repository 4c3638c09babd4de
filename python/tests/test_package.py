"""The installed package: its layout, its docstrings' examples."""

from __future__ import annotations

import doctest
import inspect
from pathlib import Path

import conicity


def test_the_installed_package_is_tested():
    # Not the source folder python/conicity (it has no compiled module).
    here = Path(conicity.__file__).resolve().parent
    assert here != Path(__file__).resolve().parents[1] / "conicity"
    assert (here / "py.typed").exists()
    assert (here / "_conicity.pyi").exists()
    assert conicity._conicity.__name__ == "conicity._conicity"


def test_public_functions_have_docstrings():
    for name in conicity.__all__:
        obj = getattr(conicity, name)
        assert inspect.getdoc(obj), name


def test_exception_classes():
    assert issubclass(conicity.InputError, conicity.ConicityError)
    assert issubclass(conicity.InputError, ValueError)
    assert issubclass(conicity.ComputationError, RuntimeError)
    assert issubclass(conicity.FileError, OSError)
    assert (conicity.InputError.exit_code, conicity.ComputationError.exit_code) == (2, 1)
    assert repr(conicity.InputError("x")) == "InputError('x')"
    assert conicity.InputError.__module__ == "conicity"


def test_docstring_examples():
    failed, attempted = doctest.testmod(conicity, optionflags=doctest.ELLIPSIS)
    assert attempted >= 4
    assert failed == 0
