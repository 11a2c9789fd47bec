"""Errors that the command line reports as bad input (exit status 2) rather than as a crash.

``BadInput`` is raised where a check of the user's input fails (a file, a field or a flag).
By the library's convention a ``ValueError`` raised by afford_jax's own code also means
"invalid argument" (and a missing file or a directory where a file belongs names the path); a ``ValueError`` raised inside another library (numpy, jax, ...) does
not, and the command line reports it as an internal error (see :mod:`afford_jax.cli`).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = str(Path(__file__).resolve().parent)


class BadInput(ValueError):
    """Input that the user must fix; reported without a traceback, exit status 2."""


def is_bad_input(exc: BaseException) -> bool:
    """True for :class:`BadInput`, and for a ``ValueError`` raised in afford_jax's own code."""
    if isinstance(exc, BadInput):
        return True
    if isinstance(exc, (FileNotFoundError, IsADirectoryError, NotADirectoryError)):
        return True  # a path the user gave (the message names it)
    if not isinstance(exc, ValueError):
        return False
    tb = exc.__traceback__
    if tb is None:
        return True  # raised by hand, not by a library call
    while tb.tb_next is not None:
        tb = tb.tb_next
    return str(Path(tb.tb_frame.f_code.co_filename).resolve()).startswith(_PACKAGE)
