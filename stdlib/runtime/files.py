"""Output files written atomically: a temporary file beside the target, then a rename.

A reader (or an interrupted writer) never sees half a file: until the rename the previous file
stays whole, and a failure or an interrupt removes the temporary file. The target's symbolic
links are followed, so that the rename happens beside the file they point to. A target that
exists and is not a regular file is never replaced: a character device or a FIFO
(``/dev/stdout``, ``/dev/null``, a named pipe) is written to as a stream, a folder or another
kind of file is refused. New files get the user's umask (``0666 & ~umask``), as ``open`` gives
them, unless they are ``private`` (mode 0600: the module cache).
"""
from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import IO, Iterator

PRIVATE_MODE = 0o600
OPEN_MODE = 0o666                        # the mode ``open`` asks for; the umask takes from it


def umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def _stream_target(path: Path) -> bool:
    """True if ``path`` is an existing character device or FIFO (written to as a stream); an
    existing target of another kind that is not a regular file is refused."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    if stat.S_ISREG(st.st_mode):
        return False
    if stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode):
        return True
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
    raise OSError(errno.EINVAL, "is not a regular file, refusing to replace it", str(path))


@contextlib.contextmanager
def open_atomic(path, binary: bool = False, private: bool = False, newline: str | None = None) -> Iterator[IO]:
    """A file object writing ``path``: a temporary file in its folder, renamed over ``path``
    when the ``with`` block ends without an exception (removed when it raises). The folder
    must exist."""
    target = Path(os.path.realpath(path))
    kind = "wb" if binary else "w"
    encoding = None if binary else "utf-8"
    with _naming(target):
        if _stream_target(target):
            with open(target, kind, encoding=encoding, newline=newline) as fh:
                yield fh
            return
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:
            os.fchmod(fd, PRIVATE_MODE if private else OPEN_MODE & ~umask())
            with os.fdopen(fd, kind, encoding=encoding, newline=newline) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


@contextlib.contextmanager
def _naming(target: Path) -> Iterator[None]:
    """An error of a write (a full disk) names the file it was for."""
    try:
        yield
    except OSError as err:
        if err.filename is None:
            raise OSError(err.errno, err.strerror, str(target)) from None
        raise


def write_atomic(path, text: str, private: bool = False) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`open_atomic`); the folder is made if
    it is missing."""
    folder = Path(path).parent
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "Not a directory", str(folder))
    folder.mkdir(parents=True, exist_ok=True)
    with open_atomic(path, private=private) as fh:
        fh.write(text)
