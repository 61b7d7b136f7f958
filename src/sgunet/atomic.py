"""Files that appear whole or not at all: write to a temporary file beside the target, fsync, then
rename over it (``os.replace`` is atomic within a folder). A failed or killed write leaves the old
file (if any) and no temporary file behind."""
from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[Path], None], mode: int = 0o644) -> None:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then make it ``path``.

    ``mode``: permissions of the result (``mkstemp`` would leave it private; data sets, checkpoints
    and reports are meant to be shared). Any exception from ``write`` propagates after clean-up."""
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """``text`` into ``path``, atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda tmp: tmp.write_text(text))
