"""Compile CasADi Functions to native code with the machine's C compiler.

The generated C source is hashed; the shared library is built once per hash into a cache
directory (``$TWINPLAN_CACHE`` or ``~/.cache/twinplan``) and loaded with ``casadi.external``, so
a second process reuses it. Without a C compiler the interpreted Function is returned and the
fallback is logged.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

FLAGS = ("-O3", "-fPIC", "-shared")


def cache_dir() -> Path:
    return Path(os.environ.get("TWINPLAN_CACHE", Path.home() / ".cache" / "twinplan"))


def compiler() -> str | None:
    """The C compiler to use: ``$CC``, else gcc, else cc; None when there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as native code (same name, inputs and outputs), or ``f`` itself without a compiler."""
    cc = compiler()
    if cc is None:
        log.warning("no C compiler found; %s stays interpreted", f.name())
        return f
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{f.name()}.c"
        gen = ca.CodeGenerator(source.name, {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        code = source.read_bytes()
        digest = hashlib.sha256(code + " ".join((cc, *FLAGS)).encode()).hexdigest()[:16]
        target = cache_dir() / f"{f.name()}_{digest}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_suffix(f".{os.getpid()}.partial")
            subprocess.run([cc, *FLAGS, str(source), "-o", str(partial), "-lm"], check=True,
                           capture_output=True)
            os.replace(partial, target)
    return ca.external(f.name(), str(target))
