"""The exception family of :mod:`study`: every error raised on purpose for bad user input.

Each subclasses ``ValueError`` and :class:`StudyError`, so the command line turns any of them
into one line and exit status 2.
"""

from __future__ import annotations

__all__ = ["StudyError"]


class StudyError(ValueError):
    """Base class of the study's user errors (a bad scenario, output, spec, ...)."""
