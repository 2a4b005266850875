"""C code compiled once per user and cached: the machinery behind bat_opt.kernels (the
candidates' arithmetic, on by default) and formulations._compiled (the NLP's functions, opt-in).

A library lives in the user's cache directory (``$BAT_OPT_CACHE_DIR``, else
``$XDG_CACHE_HOME/bat_opt``, else ``~/.cache/bat_opt``), named by a hash of what it was generated
from: the caller's parts (structure, options), the versions of bat_opt and CasADi and the source
of the modules the code comes from, so that an edit of the physics never loads a stale library.
Without a C compiler (``$CC``, else ``cc`` or ``gcc`` on PATH), or when compiling fails, there is
no library (:data:`last_failure` says why) and the caller falls back to interpreting the same
expressions.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path

#: why the last :func:`build` call returned None ("" when it did not)
last_failure = ""
#: seconds a compile may take before it counts as failed
COMPILE_TIMEOUT = 300


def cache_dir() -> Path:
    """The per-user directory of the compiled libraries."""
    if os.environ.get("BAT_OPT_CACHE_DIR"):
        return Path(os.environ["BAT_OPT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bat_opt"


def compiler() -> list[str] | None:
    """The C compiler's command: ``$CC`` if set (None if it is not an executable), else cc or gcc."""
    cc = os.environ.get("CC")
    if cc:
        argv = shlex.split(cc)
        return argv if argv and shutil.which(argv[0]) else None
    for name in ("cc", "gcc"):
        if shutil.which(name):
            return [name]
    return None


def sources_digest(files) -> str:
    """Hash of the given source files (missing ones skipped): the expressions a library was
    generated from."""
    h = hashlib.sha256()
    for f in files:
        f = Path(f)
        if f.exists():
            h.update(f.read_bytes())
    return h.hexdigest()


def key(*parts) -> str:
    """The cache key of a library: the given parts (structure, options, a sources digest) and the
    versions of bat_opt and CasADi."""
    import casadi as ca

    try:
        version = metadata.version("bat_opt")
    except metadata.PackageNotFoundError:
        version = "unknown"
    text = repr((parts, version, ca.__version__))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def build(name: str, digest: str, write_source, cflags=("-O2",)) -> Path | None:
    """The shared library ``name_digest.so`` from the cache, else compiled now from the C file
    that ``write_source(directory)`` writes there (and returns the path of); None if there is no
    compiler or compiling fails."""
    global last_failure
    last_failure = ""
    path = cache_dir() / f"{name}_{digest}.so"
    if path.exists():
        return path
    cc = compiler()
    if cc is None:
        cc_env = os.environ.get("CC")
        last_failure = (f"no C compiler: CC={cc_env!r} is not an executable" if cc_env else
                        "no C compiler: CC is not set and neither cc nor gcc is on PATH")
        return None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            src = write_source(Path(tmp))
            out = Path(tmp) / "lib.so"
            r = subprocess.run([*cc, *cflags, "-shared", "-fPIC", str(src), "-o", str(out), "-lm"],
                               capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
            if r.returncode != 0 or not out.exists():
                last_failure = f"{' '.join(cc)} failed: {r.stderr.strip()[:300]}"
                return None
            os.replace(out, path)   # atomic: a concurrent process sees no half-written library
    except (OSError, subprocess.SubprocessError, RuntimeError) as e:
        last_failure = f"compiling failed: {e}"
        return None
    return path
