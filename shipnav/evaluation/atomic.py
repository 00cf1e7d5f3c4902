"""Output files written whole, and output names owned by one run at a time.

A file is written under a temporary name in the same folder, then renamed: a reader (or a
rerun) sees either the previous file or the new one, never half of one; a failed write removes
its temporary file. :func:`owned` locks output names (files or folders) for the length of a run:
every command that writes, and the sweep on its ``--out`` folder, hold it.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from shipnav.errors import UsageError

__all__ = ["owned", "replacing", "write_bytes_atomic", "write_text_atomic"]


@contextlib.contextmanager
def replacing(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success rename it to ``path``, else remove it."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    with replacing(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def _lock_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.lock")


@contextlib.contextmanager
def owned(paths: Iterable[Path]) -> Iterator[None]:
    """Hold an exclusive lock on each output name while the block runs; refuse if another run holds one.

    The lock is ``flock`` on ``.<name>.lock`` next to the output: the kernel drops it when
    the process ends however it ends, so a killed run never blocks its rerun; the file is
    removed when the block exits. A name whose folder does not exist yet (``compare --out a/b``
    creates it) is not locked, and what is wrong with the name is left to the command's own checks.
    """
    import fcntl

    held: list[tuple[Path, int]] = []
    try:
        for path in sorted({Path(os.path.abspath(p)) for p in paths}):
            if not path.parent.is_dir():  # a folder the command will create: no other run writes there yet
                continue
            lock = _lock_path(path)
            while True:
                fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    other = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                    os.close(fd)
                    raise UsageError(
                        f"{path}: another run (pid {other}) is writing it; wait for it to finish or choose another name"
                    ) from None
                try:  # the holder before us may have removed the file after we opened it: lock the one on disk
                    same = os.fstat(fd).st_ino == os.stat(lock).st_ino
                except FileNotFoundError:
                    same = False
                if same:
                    break
                os.close(fd)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            held.append((lock, fd))
        yield
    finally:
        for lock, fd in reversed(held):
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)
