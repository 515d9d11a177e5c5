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

Reading inputs is bounded here too (`read_input`: regular files only, at most a given size;
`parse_json`: a bounded JSON parse; `loads_unique_keys`: the one JSON decode every reader
uses, refusing a key given twice in an object).
"""

from __future__ import annotations

import errno
import json
import os
import secrets
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavplan.errors import InputError

_CHUNK_BYTES = 1 << 20


# A new file's mode before the umask: the kernel applies the process's umask (and a folder's
# default ACL) to it, so an output gets the mode `open()` would have given it, and the umask
# is never read (reading it means setting it: process-wide state).
_NEW_FILE_MODE = 0o666
_TEMPORARY_NAME_TRIES = 100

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


def _create_temporary(folder: Path, name: str) -> tuple[int, str]:
    """A new file `.NAME.RANDOM.tmp` in `folder`, opened for writing: (descriptor, path).
    Created exclusively (never an existing file or link) with `_NEW_FILE_MODE`, which the
    kernel reduces by the umask, as `tempfile.mkstemp` does but with the ordinary mode
    (mkstemp's is 0o600)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_TEMPORARY_NAME_TRIES):
        tmp_name = os.path.join(folder, f".{name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp_name, flags, _NEW_FILE_MODE), tmp_name
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary file name", str(folder))


def _stage(real: Path, payload: bytes) -> str:
    fd, tmp_name = _create_temporary(real.parent, real.name)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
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


def read_input(path: str | Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of the regular file `path`, at most `max_bytes` of them.

    InputError naming the file when it cannot be read, is not a regular file (a device such
    as /dev/zero, a FIFO or a socket may never end, or block), or is larger than
    `max_bytes` (`what` names the kind of file in that message). The file is opened
    without blocking, so a FIFO is refused rather than waited on; a file whose size says it
    is too large is refused without reading it.
    """
    too_large = InputError(path, f"larger than {max_bytes // 2**20} MiB, the limit for a "
                           f"{what}", item="file")
    data = _read_regular(path, max_bytes + 1, too_large)
    if len(data) > max_bytes:   # it grew while read, or its size was not known (/proc)
        raise too_large
    return data


def read_input_head(path: str | Path, size: int) -> bytes:
    """The first `size` bytes (or fewer) of the regular file `path`; InputError as
    `read_input` for a file that cannot be read or is not a regular file."""
    return _read_regular(path, size)


def _read_regular(path: str | Path, limit: int, too_large: InputError | None = None) -> bytes:
    source = Path(path)
    try:
        fd = os.open(source, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as error:
        raise InputError(source, f"cannot read: {error.strerror or error}") from None
    try:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            kind = "a directory" if stat.S_ISDIR(status.st_mode) else "a device, FIFO or socket"
            raise InputError(source, f"cannot read: not a regular file ({kind})")
        if too_large is not None and status.st_size >= limit:
            raise too_large
        chunks: list[bytes] = []
        size = 0
        while size < limit:   # a file that grows while it is read stops here too
            chunk = os.read(fd, min(_CHUNK_BYTES, limit - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as error:
        raise InputError(source, f"cannot read: {error.strerror or error}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def check_json_values(source: str | Path, text: str, max_values: int, what: str = "file") -> None:
    """InputError when the JSON `text` may hold more than `max_values` values: every value
    but the first of a list or object follows a comma, so commas plus openings bound the
    count (linear, and it builds nothing)."""
    bound = text.count(",") + text.count("[") + text.count("{") + 1
    if bound > max_values:
        shown = f"{max_values:,}".replace(",", " ")
        raise InputError(source, f"more than {shown} JSON values, the limit for a {what}",
                         item="file")


class _DuplicateKey(Exception):
    """Raised from inside the decoder; turned into an InputError naming the file."""

    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _object_without_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    # dict() in C first: only an object whose length shrank is searched for its duplicate.
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return obj


def loads_unique_keys(source: str | Path, text: str) -> Any:
    """`json.loads(text)`, except that a key given twice in one object (JSON's RFC 8259 says
    the result is then unpredictable; Python keeps the last) is an InputError naming `source`
    and the key. Decoding errors (JSONDecodeError, RecursionError, ValueError) propagate
    for the caller to word."""
    try:
        return json.loads(text, object_pairs_hook=_object_without_duplicates)
    except _DuplicateKey as duplicate:
        raise InputError(source, f"duplicate key {json.dumps(duplicate.key)[:64]} in a JSON "
                                 "object", item="file") from None


def parse_json(source: str | Path, text: str, max_values: int, what: str = "file") -> Any:
    """`json.loads(text)`, bounded, with every failure as InputError naming `source`.

    Refused before parsing: a text that may hold more than `max_values` values
    (`check_json_values`). Refused while parsing: invalid JSON,
    nesting beyond the recursion limit, an integer literal longer than Python converts, a
    duplicate key (`loads_unique_keys`).
    """
    check_json_values(source, text, max_values, what)
    try:
        return loads_unique_keys(source, text)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON: {exc.msg} at line {exc.lineno} "
                         f"column {exc.colno}", item="file") from None
    except RecursionError:
        raise InputError(source, "JSON nested too deeply", item="file") from None
    except ValueError:   # an integer literal beyond Python's int-from-string digit limit
        raise InputError(source, "not valid JSON: a number literal with too many digits",
                         item="file") from None
