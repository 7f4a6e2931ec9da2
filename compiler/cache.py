"""The on-disk cache of generated modules (imported from their text by the runtime's ``import_text``).

A module is stored under a key made from everything that decides its text: the model file's
path, the mode, the compiler's options, the class search path (``MDLPATH`` and ``--path``) and
the compiler's own code, by content (``compiler_fingerprint``). It is named by the hash of every
file the model was read from, listed in an index file (``KEY.deps``) beside it with the sha256 of
the module's text: an edit of any of those files makes a new module, and a module whose text is
not the one stored is never executed. An entry that cannot be read, parsed or imported is
discarded and compiled again.

The cache folder must be the user's own and writable by nobody else: it is made with mode 0700,
and a folder owned by another user or writable by the group or others is refused
(``CacheFolderError``), since whoever can write it chooses the code that runs. Files are written
atomically (a temporary file, then a rename), so concurrent compiles of one model never see a
half-written module; a module once imported is kept in memory.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import threading
from pathlib import Path
from types import ModuleType

from mdlsim.dsl.diagnostics import Diagnostic, MdlError
from mdlsim.stdlib.runtime import import_text
from mdlsim.stdlib.runtime.files import write_atomic as _write_file

KEY_CHARS = 24                           # hex digits of the hashes in the cache's file names
FINGERPRINT_CHARS = 16
CACHE_MODE = 0o700
#: an index lists a few dozen files; a larger one is damaged and discarded unread
MAX_INDEX_BYTES = 1 << 20
INDEX_HEADER = "mdlsim-cache 2 sha256="
#: the compiler's own code, whose contents make the fingerprint
_SOURCE_PACKAGES = ("dsl", "compiler")
_SOURCE_SUFFIXES = (".py", ".lark")

_MODULES: dict[str, ModuleType] = {}     # module file -> the module imported from it
_LOCK = threading.Lock()
_CODE_HASH: str | None = None


class CacheFolderError(MdlError):
    """The cache folder cannot be trusted (another user's, or writable by others)."""


def cache_dir() -> Path:
    """``$MDLSIM_CACHE``, else ``$XDG_CACHE_HOME/mdlsim`` (``~/.cache/mdlsim``)."""
    root = os.environ.get("MDLSIM_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mdlsim"


def _refuse(folder: Path, why: str) -> CacheFolderError:
    return CacheFolderError(Diagnostic(
        f"refusing the module cache folder: {why}; whoever can write it chooses the code mdlc runs "
        "(make it yours with mode 0700, or set MDLSIM_CACHE to a folder of your own)", file=str(folder)))


def private_folder(folder: Path) -> bool:
    """Make ``folder`` (mode 0700) if it is missing; True if it can be used, False if it cannot
    be made (a read-only place: modules are then imported from memory). Raises
    ``CacheFolderError`` for a folder owned by another user or writable by the group or others."""
    try:
        folder.mkdir(mode=CACHE_MODE, parents=True, exist_ok=True)
        st = os.stat(folder)
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode):
        raise _refuse(folder, "it is not a folder")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise _refuse(folder, f"it belongs to another user (uid {st.st_uid})")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise _refuse(folder, f"it is writable by others (mode {stat.S_IMODE(st.st_mode):04o})")
    return True


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` via a temporary file in the same folder and an atomic rename (the user's
    umask; a device or FIFO is written to as a stream, a folder refused)."""
    _write_file(path, text)


def _regular_file_bytes(name, limit: int | None = None) -> bytes | None:
    """The content of ``name`` if it is a regular file of at most ``limit`` bytes, else None (a
    device such as /dev/zero or a FIFO is not read; opening does not wait for a FIFO's writer)."""
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    if not stat.S_ISREG(os.fstat(fd).st_mode):      # before fdopen, which refuses a folder
        os.close(fd)
        return None
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read() if limit is None else fh.read(limit + 1)
        except OSError:
            return None
    return None if limit is not None and len(data) > limit else data


def hash_sources(files) -> str:
    """sha256 over the names and contents of ``files`` (a folder, and a missing file or one that
    is not a regular file, hash as such: a file or folder made where none was changes the hash)."""
    h = hashlib.sha256()
    for f in sorted(set(files)):
        h.update(f.encode())
        data = _regular_file_bytes(f)
        if data is None:
            h.update(b"<folder>" if os.path.isdir(f) else b"<missing>")
        else:
            h.update(data)
    return h.hexdigest()


def _code_files() -> list[tuple[str, Path]]:
    """``(name in the package, path)`` of every file of the compiler's own code, by name."""
    root = Path(__file__).resolve().parent.parent
    files = []
    for pkg in _SOURCE_PACKAGES:
        folder = root / pkg
        if folder.is_dir():
            files += [(f.relative_to(root).as_posix(), f) for f in folder.rglob("*")
                      if f.suffix in _SOURCE_SUFFIXES and "__pycache__" not in f.parts]
    return sorted(files)


def compiler_fingerprint() -> str:
    """A hash of the compiler's own code by content (the front end and the compiler): a cached
    module made by other compiler code (an editable install being worked on) is never served."""
    global _CODE_HASH
    if _CODE_HASH is None:
        h = hashlib.sha256()
        for name, f in _code_files():
            h.update(f"{name}\0".encode())
            h.update(f.read_bytes())
            h.update(b"\0")
        _CODE_HASH = h.hexdigest()[:FINGERPRINT_CHARS]
    return _CODE_HASH


def search_path(paths=()) -> tuple[str, ...]:
    """The folders classes are looked up in besides the file's own: ``MDLPATH``, then ``paths``
    (``--path``), resolved."""
    raw = [p for p in os.environ.get("MDLPATH", "").split(os.pathsep) if p.strip()]
    return tuple(str(Path(p).resolve()) for p in (*raw, *paths))


def index_key(path: Path, mode: str, options_key: str, paths=()) -> str:
    """The name under which the module of ``path`` in ``mode`` with these options and this
    search path is stored."""
    key = f"{path.resolve()}|{mode}|{options_key}|{search_path(paths)!r}|{compiler_fingerprint()}"
    return hashlib.sha256(key.encode()).hexdigest()[:KEY_CHARS]


def _module_name(key: str) -> str:
    return f"mdlsim_gen_{key}"


def _remember(module_file: Path, module: ModuleType) -> None:
    with _LOCK:
        _MODULES[str(module_file)] = module


def _read_index(index: Path) -> tuple[str, list[str]] | None:
    """``(the module text's sha256, the source files)`` of an index file; None if it is missing,
    not a regular file, too large or not an index."""
    data = _regular_file_bytes(index, MAX_INDEX_BYTES)
    if data is None:
        return None
    try:
        lines = data.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return None
    if not lines or not lines[0].startswith(INDEX_HEADER):
        return None
    return lines[0][len(INDEX_HEADER):].strip(), [s for s in lines[1:] if s]


def _discard(*files: Path) -> None:
    for f in files:
        with contextlib.suppress(OSError):
            f.unlink()


def lookup(key: str) -> ModuleType | None:
    """The stored module of ``key`` if none of the files it was made from changed and its text
    is the one stored, else None (a damaged entry is removed)."""
    folder = cache_dir()
    index = folder / f"{key}.deps"
    if not index.exists() or not private_folder(folder):
        return None
    entry = _read_index(index)
    if entry is None:
        _discard(index)
        return None
    text_hash, sources = entry
    module_file = folder / f"{key}-{hash_sources(sources)[:KEY_CHARS]}.py"
    with _LOCK:
        module = _MODULES.get(str(module_file))
    if module is not None:
        return module
    data = _regular_file_bytes(str(module_file))
    if data is None:
        return None                       # a source changed since: compiled again
    if hashlib.sha256(data).hexdigest() != text_hash:
        _discard(module_file, index)
        return None
    try:
        module = import_text(data.decode("utf-8"), _module_name(key), module_file)
    except Exception:                     # noqa: BLE001 - a damaged entry is compiled again
        _discard(module_file, index)
        return None
    _remember(module_file, module)
    return module


def store(key: str, text: str, sources: tuple[str, ...], source_hash: str) -> ModuleType:
    """Write the module ``text`` made from the files ``sources`` (whose ``hash_sources`` is
    ``source_hash``) under ``key``, and import it; a cache that cannot be written is no error
    (the module is then imported from memory)."""
    folder = cache_dir()
    module_file: Path | None = folder / f"{key}-{source_hash[:KEY_CHARS]}.py"
    text_hash = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        if not private_folder(folder):
            raise PermissionError(str(folder))
        _write_file(module_file, text, private=True)
        _write_file(folder / f"{key}.deps", f"{INDEX_HEADER}{text_hash}\n" + "\n".join(sources) + "\n",
                    private=True)
    except OSError:
        module_file = None
    module = import_text(text, _module_name(key), module_file)
    if module_file is not None:
        _remember(module_file, module)
    return module
