"""Atomic output: write beside the target under a temporary name, rename into place.

A failing writer leaves nothing behind; an existing output is replaced only when asked;
an input file is never a target.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import OutputError


def check_output(output: Path, inputs: Iterable[Path] = (), overwrite: bool = False) -> None:
    """Refuse an output that is one of the inputs, or exists without ``overwrite``."""
    output = Path(output)
    target = output.resolve()
    for inp in inputs:
        if Path(inp).resolve() == target:
            raise OutputError(f"{output}: is an input; refusing to overwrite it")
    if output.exists() and not overwrite:
        raise OutputError(f"{output}: exists (use --overwrite to replace it)")
    if not output.parent.exists():
        raise OutputError(f"{output}: directory {output.parent} does not exist")


@contextlib.contextmanager
def atomic_path(output: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yields a temporary path beside ``output`` (same suffix, so drivers chosen by
    extension still work); on success renames it onto ``output``, on any error removes it.
    """
    output = Path(output)
    check_output(output, overwrite=overwrite)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{output.stem}.", suffix=f".tmp{output.suffix}", dir=output.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()  # drivers such as GPKG want to create the file themselves
    try:
        yield tmp
        os.replace(tmp, output)
    finally:
        if tmp.exists():
            tmp.unlink()
