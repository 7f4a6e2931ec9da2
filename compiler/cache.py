"""The on-disk cache of generated modules (imported from their text by the runtime's ``import_text``).

A module is stored under a key made from the model file's path, the mode, the compiler's
options and the compiler's own sources (``compiler_fingerprint``), and named by the hash of
every file the model was read from (listed in an index file beside it): an edit of any of them
makes a new module. Files are written atomically (a temporary file, then a rename), so
concurrent compiles of one model never see a half-written module; a module once imported is
kept in memory.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import threading
from pathlib import Path
from types import ModuleType

from mdlsim.stdlib.runtime import import_text

KEY_CHARS = 24                           # hex digits of the hashes in the cache's file names
FINGERPRINT_CHARS = 16
#: the compiler's own sources, whose names, sizes and times make the fingerprint
_SOURCE_FOLDERS = (("dsl", ""), ("compiler", ""), ("compiler", "codegen"), ("compiler", "structural"))
_SOURCE_SUFFIXES = (".py", ".lark")

_MODULES: dict[str, ModuleType] = {}     # module file -> the module imported from it
_LOCK = threading.Lock()
_CODE_HASH: str | None = None


def cache_dir() -> Path:
    """``$MDLSIM_CACHE``, else ``$XDG_CACHE_HOME/mdlsim`` (``~/.cache/mdlsim``)."""
    root = os.environ.get("MDLSIM_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mdlsim"


def write_atomic(path: Path, text: str) -> None:
    """Write via a temporary file in the same folder and an atomic rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def hash_sources(files) -> str:
    """sha256 over the names and contents of ``files`` (a missing file hashes as such)."""
    h = hashlib.sha256()
    for f in sorted(set(files)):
        h.update(f.encode())
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            h.update(b"<missing>")
    return h.hexdigest()


def compiler_fingerprint() -> str:
    """A hash of the compiler's own sources: a cached module made by other compiler code (an
    editable install being worked on) is never served."""
    global _CODE_HASH
    if _CODE_HASH is None:
        # file names, sizes and modification times: a few stat calls, no reading (an edit changes
        # the time; the distribution's version is only read for `mdlc --version`)
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent.parent
        for pkg, sub in _SOURCE_FOLDERS:
            folder = root / pkg / sub
            if not folder.is_dir():
                continue
            for entry in sorted(os.scandir(folder), key=lambda e: e.name):
                if entry.name.endswith(_SOURCE_SUFFIXES) and entry.is_file():
                    st = entry.stat()
                    h.update(f"{pkg}/{entry.name}:{st.st_size}:{st.st_mtime_ns};".encode())
        _CODE_HASH = h.hexdigest()[:FINGERPRINT_CHARS]
    return _CODE_HASH


def index_key(path: Path, mode: str, options_key: str) -> str:
    """The name under which the module of ``path`` in ``mode`` with these options is stored."""
    key = f"{path.resolve()}|{mode}|{options_key}|{compiler_fingerprint()}"
    return hashlib.sha256(key.encode()).hexdigest()[:KEY_CHARS]


def _module_name(key: str) -> str:
    return f"mdlsim_gen_{key}"


def _remember(module_file: Path, module: ModuleType) -> None:
    with _LOCK:
        _MODULES[str(module_file)] = module


def lookup(key: str) -> ModuleType | None:
    """The stored module of ``key`` if none of the files it was made from changed, else None."""
    folder = cache_dir()
    index = folder / f"{key}.deps"
    try:
        if not index.is_file():
            return None
        digest = hash_sources(index.read_text().splitlines())
        module_file = folder / f"{key}-{digest[:KEY_CHARS]}.py"
        if not module_file.is_file():
            return None
        with _LOCK:
            module = _MODULES.get(str(module_file))
        if module is None:
            module = import_text(module_file.read_text(encoding="utf-8"), _module_name(key), module_file)
            _remember(module_file, module)
        return module
    except OSError:
        return None


def store(key: str, text: str, sources: tuple[str, ...], source_hash: str) -> ModuleType:
    """Write the module ``text`` made from the files ``sources`` (whose ``hash_sources`` is
    ``source_hash``) under ``key``, and import it; a cache that cannot be written is no error
    (the module is then imported from memory)."""
    folder = cache_dir()
    module_file: Path | None = folder / f"{key}-{source_hash[:KEY_CHARS]}.py"
    try:
        write_atomic(module_file, text)
        write_atomic(folder / f"{key}.deps", "\n".join(sources) + "\n")
    except OSError:
        module_file = None
    module = import_text(text, _module_name(key), module_file)
    if module_file is not None:
        _remember(module_file, module)
    return module
