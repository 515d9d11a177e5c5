"""Writing outputs safely: every command that writes files goes through here.

Rules (one implementation for all of them):
- all outputs of a command are checked before any is written: the folder exists (or, with
  `create_folders`, its nearest existing ancestor is a folder) and is writable; the target
  is absent or a regular file (a symlink is followed: a link to a regular file writes that
  file, a link to a device, FIFO or folder is refused);
- an output is never one of the inputs nor another output (same resolved path, or the same
  file through a hard link: st_dev and st_ino);
- each file is written to a temporary file in its own folder, fsynced, then renamed over
  the target, so readers see the old file or the whole new one;
- all temporary files are written before the first rename: if any write fails, no output is
  left (temporary files and folders created here are removed) and an InputError names the
  file and the option.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mavplan.errors import InputError


def _read_umask() -> int:
    # os.umask can only be read by setting it; do it once, at import, before threads start.
    umask = os.umask(0)
    os.umask(umask)
    return umask


# 0o666 less the umask: the mode `open()` would have given a new file.
_DEFAULT_FILE_MODE = 0o666 & ~_read_umask()

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


@dataclass(frozen=True)
class Output:
    """One file a command will write: `path` as given, `option` naming it in errors
    (e.g. "-o", "--plot"); `new_only` refuses an existing file (tlogs are never replaced)."""

    path: Path
    option: str | None = None
    new_only: bool = False


@dataclass(frozen=True)
class _Checked:
    output: Output
    real: Path                      # symlinks resolved: the file that will be replaced
    identity: tuple[int, int] | None


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _kind(mode: int) -> str | None:
    for test, name in _KINDS:
        if test(mode):
            return name
    return None


def _nearest_folder(path: Path) -> Path:
    for candidate in path.parents:
        if os.path.lexists(candidate):
            return candidate
    return Path(".")


def _check_one(output: Output, create_folders: bool) -> _Checked:
    path, option = Path(output.path), output.option
    if not str(output.path) or "\0" in str(output.path):
        raise InputError(repr(str(output.path)), "is not a file name", item=option)
    real = Path(os.path.realpath(path))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as error:
        raise InputError(path, f"cannot write: {error.strerror or error}", item=option) from None
    if st is not None:
        if output.new_only:
            raise InputError(path, "already exists (it is never overwritten)", item=option)
        kind = _kind(st.st_mode)
        if kind is not None:
            raise InputError(path, f"is {kind}: only regular files are replaced", item=option)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(path, "is not a regular file: only regular files are replaced",
                             item=option)
    elif os.path.islink(path) and output.new_only:
        raise InputError(path, "already exists (a dangling link; it is never overwritten)",
                         item=option)
    folder = real.parent
    if not folder.is_dir():
        if os.path.lexists(folder):
            raise InputError(path, f"{path.parent} is not a folder", item=option)
        if not create_folders:
            raise InputError(path, f"folder {path.parent} does not exist", item=option)
        folder = _nearest_folder(folder)
        if not folder.is_dir():
            raise InputError(path, f"{folder} is not a folder", item=option)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(path, f"folder {folder} is not writable", item=option)
    return _Checked(output, real, (st.st_dev, st.st_ino) if st is not None else None)


def check_outputs(outputs: Sequence[Output], inputs: Sequence[str | Path | None] = (), *,
                  create_folders: bool = False) -> list[Path]:
    """Check every output against the rules above; returns the real paths to write.

    InputError (naming the file and its option) on the first broken rule; nothing is
    touched on disk."""
    checked = [_check_one(o, create_folders) for o in outputs]
    for given in inputs:
        if given is None or "\0" in str(given):
            continue
        real_in, ident_in = Path(os.path.realpath(given)), _identity(Path(given))
        for c in checked:
            if c.real == real_in or (ident_in is not None and c.identity == ident_in):
                raise InputError(c.output.path, f"would overwrite the input {given}", item=c.output.option)
    for i, a in enumerate(checked):
        for b in checked[i + 1:]:
            if a.real == b.real or (a.identity is not None and a.identity == b.identity):
                raise InputError(b.output.path, f"is also the output of {a.output.option or a.output.path}",
                                 item=b.output.option)
    return [c.real for c in checked]


def _stage(real: Path, payload: bytes) -> str:
    fd, tmp_name = tempfile.mkstemp(prefix=f".{real.name}.", suffix=".tmp", dir=real.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, _DEFAULT_FILE_MODE)
    except BaseException:
        _unlink(tmp_name)
        raise
    return tmp_name


def _unlink(name: str | Path) -> None:
    try:
        os.unlink(name)
    except OSError:
        pass


def _make_folders(folder: Path) -> list[Path]:
    """mkdir -p; returns the folders it created, deepest last."""
    missing = []
    while not os.path.lexists(folder):
        missing.append(folder)
        folder = folder.parent
    for made in reversed(missing):
        os.mkdir(made)
    return list(reversed(missing))


def write_outputs(files: Sequence[tuple[Output, bytes | str]],
                  inputs: Sequence[str | Path | None] = (), *,
                  create_folders: bool = False) -> list[Path]:
    """Check all outputs (`check_outputs`), then write them all or none; returns the paths
    as given."""
    reals = check_outputs([o for o, _ in files], inputs, create_folders=create_folders)
    created: list[Path] = []
    staged: list[tuple[str, Path]] = []
    renamed: list[Path] = []
    current: Output | None = None
    try:
        for (output, data), real in zip(files, reals):
            current = output
            if create_folders:
                created.extend(_make_folders(real.parent))
            payload = data.encode("utf-8") if isinstance(data, str) else data
            staged.append((_stage(real, payload), real))
        for (tmp_name, real), (output, _) in zip(staged, files):
            current = output
            os.replace(tmp_name, real)
            renamed.append(real)
    except BaseException as error:
        for tmp_name, _ in staged:
            _unlink(tmp_name)
        for real in renamed:
            _unlink(real)
        for folder in reversed(created):
            try:
                os.rmdir(folder)
            except OSError:
                pass
        if isinstance(error, OSError) and current is not None:
            raise InputError(current.path, f"cannot write: {error.strerror or error}",
                             item=current.option) from None
        raise
    return [Path(o.path) for o, _ in files]


def write_atomic(path: str | Path, data: bytes | str, *, option: str | None = None,
                 inputs: Sequence[str | Path | None] = ()) -> Path:
    """Write one output by the rules above (see `write_outputs`)."""
    return write_outputs([(Output(Path(path), option), data)], inputs)[0]
