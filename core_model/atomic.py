"""Writing outputs all at once: into a temporary sibling, renamed into place when complete.

An export that is interrupted (an error, Ctrl-C, a full disk) leaves the destination as it
was and removes its temporary sibling; a reader never sees half a file.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.partial-{uuid.uuid4().hex[:8]}")


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; it replaces path when the block ends without error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    work = _sibling(path)
    try:
        yield work
        os.replace(work, path)
    except BaseException:
        work.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_files_in(folder: str | Path) -> Iterator[Path]:
    """Yield a temporary folder whose files move into folder when the block ends without error.

    A new folder appears whole (one rename); into an existing one each file is replaced by a
    rename, so every file there is either the old one or the complete new one.
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    work = _sibling(folder)
    work.mkdir()
    try:
        yield work
        if not folder.exists():
            os.replace(work, folder)
        else:
            for path in sorted(work.iterdir()):
                os.replace(path, folder / path.name)
            work.rmdir()
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
