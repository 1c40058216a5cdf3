"""Where numba keeps the compiled model, keyed on the model's source.

numba's ``cache=True`` invalidates a cached function when *its own* file changes,
not when a function it inlines from another file does: after an edit of
``circuit/rhs.py`` the cached integrator (a closure built by ``solvers/rodas4.py``) would silently
run the old right-hand side.  The cache directory is therefore named after a hash
of every source file of the compiled layers (components, effects, circuit,
solvers); a change anywhere gives a fresh cache.  Imported (for its side effect)
before any compiled module.  A user's ``NUMBA_CACHE_DIR`` is respected as the root.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

#: the package folders of the compiled model
LAYERS = ("components", "effects", "circuit", "solvers")


def source_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for layer in LAYERS:
        for f in sorted((root / layer).glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    h.update((root / "_jit.py").read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("HAFO_ID_NUMBA_CACHE_ROOT") or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "hafo-id")
    return Path(base) / f"numba-{source_hash()}"


def configure() -> Path:
    path = cache_dir()
    os.environ.setdefault("HAFO_ID_NUMBA_CACHE_ROOT", str(path.parent))
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    if "numba" in sys.modules:
        import numba

        numba.config.CACHE_DIR = str(path)
    return path


CACHE_DIR = configure()
