"""Exceptions for input that symcal refuses, each naming where the problem is."""

from __future__ import annotations

__all__ = ["SymcalError", "ModelError", "CampaignError", "InputError", "OutputError"]


class SymcalError(ValueError):
    """Base class of every user-facing symcal error.

    The CLI prints ``str(error)`` on one line and exits with status 2.
    """


class InputError(SymcalError):
    """A bad value on the command line or in an API call."""


class ModelError(SymcalError):
    """A robot model file that is malformed or inconsistent.

    Parameters
    ----------
    message : str
        What is wrong.
    file : str, optional
        The model file.
    key : str, optional
        The offending key, dotted (``link[2].alpha``).
    """

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        self.file, self.key, self.message = file, key, message
        where = ":".join(str(w) for w in (file, key) if w)
        super().__init__(f"{where}: {message}" if where else message)


class CampaignError(SymcalError):
    """A campaign CSV that is malformed, with the file, line and column.

    Parameters
    ----------
    message : str
        What is wrong.
    file : str, optional
        The CSV file.
    line : int, optional
        1-based line number in the file (the header is line 1).
    column : int or str, optional
        1-based column number, or the column name.
    """

    def __init__(self, message: str, file: str | None = None,
                 line: int | None = None, column: int | str | None = None):
        self.file, self.line, self.column, self.message = file, line, column, message
        parts = [str(file or "<campaign>")]
        if line is not None:
            parts.append(f"line {line}")
        if column is not None:
            parts.append(f"column {column}")
        super().__init__(f"{', '.join(parts)}: {message}")


class OutputError(SymcalError):
    """An output that cannot be written (its folder is read-only, the disk is full, ...)."""
