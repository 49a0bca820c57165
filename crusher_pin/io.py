"""File output that is whole or absent: temporary file, fsync, rename; result sets with a manifest.

A file is written to a temporary file in the same folder, flushed to disk,
given the permissions the process's umask asks for (0644 under umask 022) and
renamed onto its name, so an interrupted run leaves the old file or the new
one, never half of one. A *set* of files (a run's npz, csv, metrics and figure)
ends with a manifest listing every member's size and SHA-256, written last:
:func:`check_set` refuses a set whose manifest is missing or disagrees.
"""

from __future__ import annotations

import contextvars
import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from .errors import CrusherError, ResultError

MANIFEST_SUFFIX = ".manifest.json"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - not every platform opens folders
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | Path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; on success fsync it, give it the umask's
    permissions and rename it onto ``path``."""
    path = Path(path)
    missing = [p for p in path.parents if not p.exists()]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        made = _MADE.get()
        if made is not None:
            made.extend(missing)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix,
                                   dir=path.parent)
    except OSError as exc:
        raise ResultError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        raise ResultError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


#: the folders :func:`output_folder` made inside the innermost :func:`removing_empty_folders`
_MADE: contextvars.ContextVar[list | None] = contextvars.ContextVar("made_folders", default=None)


@contextmanager
def removing_empty_folders():
    """Inside it, every folder :func:`output_folder` makes is noted; if the block raises, those
    still empty are removed again (deepest first), so a command that fails after making its
    output folder — a run refused by the engine, a design that cannot be made — leaves nothing
    behind. The command line runs every command inside it."""
    made: list[Path] = []
    token = _MADE.set(made)
    try:
        yield made
    except BaseException:
        for folder in sorted(made, key=lambda p: len(p.parts), reverse=True):
            try:
                folder.rmdir()  # only an empty folder goes
            except OSError:
                pass
        raise
    finally:
        _MADE.reset(token)


def output_folder(path: str | Path) -> Path:
    """``path`` as a folder results can be written into (made if missing), checked before any
    work: :class:`ResultError` when it is a file, or cannot be made or written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ResultError(f"output folder {path} is a file, not a folder")
    missing = [p for p in (path, *path.parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultError(f"cannot make the output folder {path}: {exc.strerror or exc}") from None
    made = _MADE.get()
    if made is not None:
        made.extend(missing)
    if not os.access(path, os.W_OK | os.X_OK):
        raise ResultError(f"cannot write into the output folder {path}: permission denied")
    return path


def read_text(path: str | Path, what: str, error: type[CrusherError] = ResultError) -> str:
    """The text of the file ``path`` (UTF-8), or one line of ``error`` naming ``what`` the file
    was to be, the path and why it cannot be read: missing, unreadable, or not text (the
    first byte that is not UTF-8, and its offset). Every reader of a text file in the package
    starts here, so a binary file where a text is expected is a message, never a traceback."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path} is not text: byte 0x{data[exc.start]:02x} at offset "
                    f"{exc.start} is not UTF-8 (a binary file, or the wrong file?)") from None


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as indented JSON atomically."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_with(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` and move the result onto ``path`` atomically."""
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)


def savefig(fig, path: str | Path, **kwargs) -> Path:
    """Save a Matplotlib figure atomically (format from the suffix)."""
    path = Path(path)
    return write_with(path, lambda tmp: fig.savefig(tmp, format=path.suffix.lstrip("."),
                                                    **kwargs))


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def manifest_path(stem: str | Path) -> Path:
    """The manifest of the result set whose files share ``stem`` (a path without suffix)."""
    stem = Path(stem)
    return stem.with_name(stem.name + MANIFEST_SUFFIX)


def write_set(stem: str | Path, writers: dict[str, Callable[[Path], None]]) -> list[Path]:
    """Write a result set: ``writers`` maps each member's file name to a writer; the
    manifest goes last. Any old manifest is removed first, so a set interrupted half-way
    is recognised as incomplete. Returns the members' paths and the manifest's."""
    stem = Path(stem)
    man = manifest_path(stem)
    if man.exists():
        man.unlink()
    paths: list[Path] = []
    try:  # a set is written whole or not at all: on failure (a full disk) its members go
        for name, writer in writers.items():
            paths.append(write_with(stem.parent / name, writer))
        entries = {p.name: {"bytes": p.stat().st_size, "sha256": _digest(p)} for p in paths}
        write_json(man, {"files": entries})
    except BaseException:
        for p in paths:
            p.unlink(missing_ok=True)
        raise
    return paths + [man]


def check_set(member: str | Path, stem: str | Path) -> None:
    """Raise :class:`ResultError` unless the set ``stem`` that ``member`` belongs to is whole."""
    member, man = Path(member), manifest_path(stem)
    if not man.is_file():
        raise ResultError(f"{member} belongs to an incomplete result set: {man.name} is missing "
                          f"(the run that wrote it was interrupted); simulate it again")
    try:
        files = json.loads(man.read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ResultError(f"{man} is not a result-set manifest: {exc}") from None
    if not isinstance(files, dict) or member.name not in files:
        what = (f"does not list {member.name}" if isinstance(files, dict)
                else f"has 'files' = {type(files).__name__}, not a table of members")
        raise ResultError(f"{man} is not the manifest of {member}: it {what}")
    for name, entry in files.items():
        if not (isinstance(name, str) and isinstance(entry, dict)
                and isinstance(entry.get("bytes"), int) and isinstance(entry.get("sha256"), str)
                and "/" not in name and name not in ("", ".", "..")):
            raise ResultError(f"{man}: member {name!r} is not {{bytes: int, sha256: str}} of a "
                              f"file beside it")
        p = man.parent / name
        if not p.is_file() or p.stat().st_size != entry.get("bytes") or _digest(p) != entry.get(
                "sha256"):
            raise ResultError(f"the result set of {member} is incomplete or changed: {name} "
                              f"does not match {man.name}")
