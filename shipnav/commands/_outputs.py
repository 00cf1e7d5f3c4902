"""Output paths of the commands: checked before any work starts, owned while a run writes them.

:func:`check_file` and :func:`check_folder` raise :class:`~shipnav.errors.UsageError` (one line,
exit 2) for an output that cannot be written: a missing or read-only parent folder, a folder
where a file is wanted or a file where a folder is wanted, an existing file without ``--force``.
:func:`~shipnav.evaluation.atomic.owned` (imported here for the commands) holds an exclusive
lock on each output name for the length of a run, so two runs onto one name never mix their
files: the second is refused while the first runs.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from shipnav.errors import UsageError
from shipnav.evaluation.atomic import owned

__all__ = ["check_distinct", "check_file", "check_folder", "owned"]  # owned: shipnav.evaluation.atomic


def _check_parent(path: Path) -> None:
    parent = path.parent
    if not parent.exists():
        raise UsageError(f"{path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise UsageError(f"{path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: folder {parent} is not writable")


def check_file(path: str | os.PathLike[str], *, force: bool | None, option: str = "output") -> Path:
    """Check that ``path`` can be written as a file; ``force`` False refuses an existing one (None: overwriting is the rule)."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; {option} expects a file name")
    _check_parent(path)
    if path.exists() and force is False:
        raise UsageError(f"{path}: exists; use --force to overwrite it")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{path}: exists and is not writable")
    return path


def check_folder(path: str | os.PathLike[str], *, names: Iterable[str] = (), force: bool | None = None, option: str = "output") -> Path:
    """Check that ``path`` is (or can be created as) a writable folder; with ``force`` False, none of ``names`` may exist in it."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise UsageError(f"{path}: is a file; {option} expects a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f"{path}: folder is not writable")
        for name in names:
            target = path / name
            if target.is_dir():
                raise UsageError(f"{target}: is a folder, in the way of an output file")
            if force is False and target.exists():
                raise UsageError(f"{target}: exists; use --force to overwrite it")
    else:
        _check_parent(path)
    return path


def check_distinct(**paths: Path | None) -> None:
    """Refuse two options naming the same file (``simulate -o X --summary X``)."""
    seen: dict[Path, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = Path(os.path.abspath(path))
        if key in seen:
            raise UsageError(f"{path}: given as both {seen[key]} and {option}; they must be different files")
        seen[key] = option
