"""Output paths checked before any work: a folder to write into, or a file to create.

Each check raises `RunFileError` with the path and the reason in one line, and creates
missing parent folders, so a long computation never ends on an unwritable destination.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import RunFileError


def output_folder(path: str | Path) -> Path:
    """``path`` as a writable folder (created if missing)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunFileError(f"{path}: exists and is not a folder; --out names a folder here")
    _make(path)
    if not os.access(path, os.W_OK):
        raise RunFileError(f"{path}: the folder is not writable")
    return path


def output_file(path: str | Path) -> Path:
    """``path`` as a file that can be created in a writable folder (created if missing)."""
    path = Path(path)
    if path.is_dir():
        raise RunFileError(f"{path}: is a folder; give a file path")
    _make(path.parent)
    if not os.access(path.parent, os.W_OK):
        raise RunFileError(f"{path}: the folder {path.parent} is not writable")
    return path


def new_output_file(path: str | Path, overwrite: bool = False) -> Path:
    """`output_file` for a derived file (an export, an animation): an existing ``path`` is
    refused unless ``overwrite``."""
    path = output_file(path)
    if path.exists() and not overwrite:
        raise RunFileError(f"{path}: exists; give --overwrite to replace it")
    return path


def _make(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFileError(f"{folder}: cannot create the folder ({exc.strerror})") from None
