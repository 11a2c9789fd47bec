"""Output paths of the command line: checked before the work starts, written atomically."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from afford_jax._errors import BadInput


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def check_output_file(
    path: str | Path, flag: str, inputs: Iterable[str | Path | None] = ()
) -> Path:
    """Refuse an output file that cannot be written or that is one of ``inputs``.

    ``flag`` names the option in the messages (``--out``). Checks that the path is not a
    folder, that its folder exists and is writable, and that it is none of the input files.
    Raises :class:`~afford_jax.cli.BadInput`; returns the path.
    """
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise BadInput(f"{flag} {str(path)!r} is a folder; give a file name")
    folder = p.parent
    if not folder.is_dir():
        raise BadInput(f"{flag} {str(path)!r}: the folder {str(folder)!r} does not exist")
    for inp in inputs:
        if inp is not None and str(inp) != "" and _same(p, Path(inp)):
            raise BadInput(
                f"{flag} {str(path)!r} is the input {str(inp)!r}; refusing to overwrite it"
            )
    if not os.access(folder, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise BadInput(f"{flag} {str(path)!r} cannot be written (permission denied)")
    return p


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``:
    a reader (or a killed writer) never leaves a half-written file."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return p
