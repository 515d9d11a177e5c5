"""Atomic file writing (temporary file beside the target, then rename) and bounded reading
of input files (`read_input`: regular files only, at most a given size)."""

from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

from mavplan.errors import InputError

_CHUNK_BYTES = 1 << 20


def _read_umask() -> int:
    # os.umask can only be read by setting it; do it once, at import, before threads start.
    umask = os.umask(0)
    os.umask(umask)
    return umask


# 0o666 less the umask: the mode `open()` would have given a new file.
_DEFAULT_FILE_MODE = 0o666 & ~_read_umask()


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write `data` to `path` so that readers see the old file or the whole new one.

    The file gets the usual permissions (0o666 less the umask), not mkstemp's 0o600.
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                    dir=target.parent if str(target.parent) else ".")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, _DEFAULT_FILE_MODE)
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return target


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


def parse_json(source: str | Path, text: str, max_values: int, what: str = "file") -> Any:
    """`json.loads(text)`, bounded, with every failure as InputError naming `source`.

    Refused before parsing: a text that may hold more than `max_values` values
    (`check_json_values`). Refused while parsing: invalid JSON,
    nesting beyond the recursion limit, an integer literal longer than Python converts.
    """
    check_json_values(source, text, max_values, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON: {exc.msg} at line {exc.lineno} "
                         f"column {exc.colno}", item="file") from None
    except RecursionError:
        raise InputError(source, "JSON nested too deeply", item="file") from None
    except ValueError:   # an integer literal beyond Python's int-from-string digit limit
        raise InputError(source, "not valid JSON: a number literal with too many digits",
                         item="file") from None
