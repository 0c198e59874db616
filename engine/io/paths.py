"""Output paths checked before any work, and the one guard every file we write passes.

Each check raises `RunFileError` with the path and the reason in one line, and creates
missing parent folders, so a long computation never ends on an unwritable destination.
The guard's rules, for every command that writes (export, animate, plot, graph show,
report, sweep; the run file has its own in `engine.io.writer.check_target`):

- a file that a live run is writing is never replaced, even with ``--overwrite``;
- a file we did not write is never replaced: `new_output_file`'s ``ours`` recognises a
  file of our kind, and a folder we fill keeps a manifest of what it owns (`OwnedFolder`);
- a file is written under a temporary name beside it and moved into place only when
  complete (`staged`): no partial output under its final name, and without
  ``--overwrite`` the move is an exclusive create;
- a full disk anywhere gives `NoSpaceError` (exit 4) naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from ..errors import NoSpaceError, RunFileError
from .lock import busy, is_live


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
    """``path`` as a file that can be created in a writable folder (created if missing);
    a path ending in a separator names a folder and is refused."""
    if str(path).endswith(("/", os.sep)):
        raise RunFileError(f"{path}: names a folder (it ends in {os.sep}); give a file path")
    path = Path(path)
    if path.is_dir():
        raise RunFileError(f"{path}: is a folder; give a file path")
    _make(path.parent)
    if not os.access(path.parent, os.W_OK):
        raise RunFileError(f"{path}: the folder {path.parent} is not writable")
    return path


def new_output_file(path: str | Path, overwrite: bool = False,
                    ours: Callable[[Path], bool] | None = None, kind: str = "") -> Path:
    """`output_file` for a derived file (an export, an animation, a figure): a file a live
    run writes is refused, an existing ``path`` is refused unless ``overwrite``, and, with
    ``ours``, even then unless ``ours(path)`` says it is a file of our ``kind``."""
    path = output_file(path)
    if is_live(path):
        raise busy(path, "a live run's file is never replaced; choose another output path")
    if path.exists():
        if not overwrite:
            raise RunFileError(f"{path}: exists; give --overwrite to replace it")
        if ours is not None and not ours(path):
            raise RunFileError(f"{path}: exists and is not {kind or 'a file ppc-swarm wrote'}; "
                               "refusing to replace it even with --overwrite")
    return path


def written_by_ppc_swarm(path: Path) -> bool:
    """True when ``path`` is an HDF5 file whose ``/h5md/creator`` is ppc-swarm (a run file
    or an export)."""
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            name = f["h5md/creator"].attrs.get("name", b"")
    except (OSError, KeyError, ValueError):
        return False
    return (name.decode() if isinstance(name, bytes) else str(name)) == "ppc-swarm"


def no_space(exc: OSError) -> bool:
    """True for the OS's (or HDF5's) "no space left on device"."""
    return getattr(exc, "errno", None) == errno.ENOSPC or "No space" in str(exc)


@contextlib.contextmanager
def staged(path: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write; on success move it to ``path``
    (without ``overwrite`` exclusively: a file that appeared meanwhile is refused). On any
    failure the temporary file is removed and ``path`` is as it was; a full disk raises
    `NoSpaceError` naming ``path``."""
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # an exclusive create of the finished file
            except FileExistsError:
                raise RunFileError(f"{path}: appeared while it was being written; kept it "
                                   "(give --overwrite to replace it)") from None
    except OSError as exc:
        if no_space(exc):
            raise NoSpaceError(path) from None
        raise
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


class OwnedFolder:
    """A folder a command fills (``report``, ``sweep``): it writes a file only where none
    is, or where its manifest (`MANIFEST`, in the folder) says it wrote the one there; every
    write is `staged` and recorded in the manifest."""

    MANIFEST = ".ppc-swarm-owned.json"

    def __init__(self, path: str | Path, command: str) -> None:
        self.path = output_folder(path)
        self.command = command
        manifest = self.path / self.MANIFEST
        self.owned: set[str] = set()
        if manifest.exists():
            try:
                data = json.loads(manifest.read_text(encoding="utf-8"))
                self.owned = {str(name) for name in data["files"]}
            except (OSError, ValueError, KeyError, TypeError):
                raise RunFileError(f"{manifest}: not a manifest ppc-swarm wrote (a JSON "
                                   "object with 'files'); remove it or choose another --out") \
                    from None

    def claim(self, name: str) -> Path:
        """The path of ``name`` in the folder, refused (`RunFileError`) when a file is there
        that this folder's manifest does not own."""
        target = self.path / name
        if target.exists() and name not in self.owned:
            raise RunFileError(f"{target}: exists and was not written by ppc-swarm "
                               f"{self.command}; refusing to replace it (move it or choose "
                               "another --out)")
        return target

    @contextlib.contextmanager
    def write(self, name: str) -> Iterator[Path]:
        """`staged` write of ``name`` (after `claim`), then recorded in the manifest."""
        target = self.claim(name)
        target.parent.mkdir(parents=True, exist_ok=True)
        with staged(target, overwrite=True) as tmp:
            yield tmp
        self.own(name)

    def write_text(self, name: str, text: str) -> Path:
        """Write ``text`` as ``name`` (UTF-8), `staged` and owned."""
        with self.write(name) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return self.path / name

    def own(self, name: str) -> None:
        """Record ``name`` (written by this command) in the manifest."""
        if name in self.owned and (self.path / self.MANIFEST).exists():
            return
        self.owned.add(name)
        manifest = self.path / self.MANIFEST
        with staged(manifest, overwrite=True) as tmp:
            tmp.write_text(json.dumps({"written_by": f"ppc-swarm {self.command}",
                                       "files": sorted(self.owned)}, indent=1) + "\n",
                           encoding="utf-8")


def _make(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFileError(f"{folder}: cannot create the folder ({exc.strerror})") from None
