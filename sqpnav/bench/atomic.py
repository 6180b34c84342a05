"""Atomic writes of result files: a save cut short never leaves a truncated file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["write_atomic"]


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and ``os.replace``.

    The temporary file lives in ``path``'s directory (same file system, so the
    rename is atomic) and is flushed and fsync'ed before the rename: a reader, or
    a run interrupted at any point (SIGINT, SIGKILL, a full disk), sees either the
    old file or the new one. ``os.devnull`` is written to directly. An existing
    file's permission bits are kept. Raises ``OSError`` when the write fails (the
    old file is then left as it was and the temporary file is removed).
    """
    p = Path(path)
    if os.path.realpath(p) == os.path.realpath(os.devnull):
        p.write_text(text, encoding="utf-8")
        return
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        with contextlib.suppress(OSError):
            os.chmod(tmp, os.stat(p).st_mode & 0o7777 if p.exists() else 0o644)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
