"""The exceptions of the conicity package.

Every error the tool reports is a :class:`ConicityError`; its message is
exactly the line the command line prints after ``conicity: error: `` (file,
line and field where the input is at fault).
"""

from __future__ import annotations


class ConicityError(Exception):
    """Base class of the errors of the conicity tool.

    ``exit_code`` is the command line's exit status for the same error.
    """

    exit_code: int = 2


class InputError(ConicityError, ValueError):
    """Bad input: a malformed file, field, key, value or argument (the
    command line exits with status 2)."""

    exit_code = 2


class ComputationError(ConicityError, RuntimeError):
    """A computation failed on valid input: a filter step, an eigenvalue
    search (the command line exits with status 1)."""

    exit_code = 1


class FileError(ConicityError, OSError):
    """A file could not be read or written (the command line exits with
    status 2)."""

    exit_code = 2


class ConicityWarning(UserWarning):
    """A note or warning of the tool that is not an error: what the command
    line prints on stderr before its summary (the track record's offset
    found, a recording whose speed strays from the configured one)."""


__all__ = ["ConicityError", "InputError", "ComputationError", "FileError", "ConicityWarning"]

# Shown and pickled as conicity.InputError etc., where users import them.
for _cls in (ConicityError, InputError, ComputationError, FileError, ConicityWarning):
    _cls.__module__ = "conicity"
del _cls
