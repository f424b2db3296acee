"""Reading and writing files safely: bounded reads, atomic writes, one-line errors.

A file read here is read with a size limit (so that /dev/zero or a huge file is refused, not read
for ever); a file written here goes to a temporary name beside its target, is flushed to disk and
renamed into place, so that a crash or a full disk never leaves half a file, and the temporary
file is removed when the write fails.
"""

import os
from pathlib import Path

from .config import ConfigError


class OutputError(RuntimeError):
    """A run folder that cannot be written (full disk, read-only, no permission); the message is one
    line naming the file and what is kept."""


def read_bounded(path, limit: int, what: str) -> bytes:
    """The bytes of the file `path`, at most `limit` of them; anything else is a ConfigError
    naming the file (`what` says what it should be: "scene file")."""
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a {what}") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the {what} ({e.strerror or e})") from None
    if len(data) > limit:
        raise ConfigError(f"{path}: larger than {limit} bytes; a {what} is allowed at most {limit}")
    return data


def fsync_directory(path) -> None:
    """Make a rename or a new file in directory `path` durable (where the system allows it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def temporary_name(path: Path) -> Path:
    """The name a file is written under before it is renamed to `path`."""
    return path.with_name(f".{path.name}.partial")


def write_atomic(path, data: bytes, kept=None) -> None:
    """Write `data` to `path` through a temporary file renamed into place; an OSError becomes an
    OutputError naming `path` and saying what is kept (the text `kept()` returns), with no
    temporary file left."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OutputError(f"{path}: cannot write ({e.strerror or e}){'; ' + kept() if kept else ''}") from None
    fsync_directory(path.parent)
