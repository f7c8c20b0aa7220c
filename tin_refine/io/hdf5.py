"""HDF5 files built in memory and written to disk in one piece.

On a full disk, HDF5 writing straight to its file fails inside its own buffers, and
h5py 3.x then crashed the process (SIGSEGV) when the half-closed file's objects were
freed. Built in memory (the core driver, no backing store), the file reaches the disk
through one ordinary write, whose failure is a plain ``OSError``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

# Growth step of the in-memory image: large enough that a grid of millions of cells is
# not copied over and over as it grows.
_BLOCK = 1 << 24


@contextlib.contextmanager
def hdf5_file(path: str | os.PathLike[str]) -> Iterator[Any]:
    """A new ``h5py.File`` for ``path``, built in memory and written when the block ends
    without an error (nothing is written after an error)."""
    import h5py

    f = h5py.File(str(path), "w", driver="core", backing_store=False, block_size=_BLOCK)
    try:
        yield f
        f.flush()
        image = f.id.get_file_image()
    finally:
        f.close()
    with open(path, "wb") as out:
        out.write(image)
