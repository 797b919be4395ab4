"""Compile CasADi-generated C to native code with the machine's C compiler, cached by content.

The generated C sources are hashed together with the compiler and its flags; the shared library
is built once per hash into a cache directory (``$TWINPLAN_CACHE`` or ``~/.cache/twinplan``)
under a file lock, so concurrent processes asking for the same code build it once and every
later process reuses it. ``compiled(f)`` does this for a Function (loaded back with
``casadi.external``); ``compiled_nlp(solver)`` for all the functions an ``nlpsol`` evaluates
(loaded back with ``nlpsol(name, plugin, library)``), each generated as its own translation
unit and compiled on the cores at once, then linked into one library: the Lagrangian Hessian
and the constraint Jacobian, most of the code, build side by side, so a build takes about
as long as its largest function (figures: docs/benchmarks.md). Within a process,
an NLP whose graph was compiled before (the same serialized functions, as a study's tasks that
differ only in parameters, bounds and guess have) reuses that library without generating its
source again. Without a C compiler the interpreted objects are returned and the fallback is
logged; so they are when an NLP's generated source is larger than ``max_nlp_source()``
(``NotCompiled`` says why).
"""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

FLAGS = ("-O3", "-fPIC")
# The NLP's sources run to megabytes; at -O1 gcc builds them several times faster than at -O3
# and the code runs about as fast (the evaluations are long straight-line arithmetic).
NLP_FLAGS = ("-O1", "-fPIC")


# Chosen: the largest NLP source gcc -O1 builds here in about a minute is 15 MB (1 GB of
# memory); its time and memory grow faster than the source's
# size (a 1.1 GB source held 11.6 GB and had not finished after 10 min on this 2-core, 23 GB
# machine). Above the limit the build would cost more than it saves; $TWINPLAN_MAX_NLP_SOURCE_MB
# raises it on a larger machine.
MAX_NLP_SOURCE_MB = 64.0


class NotCompiled(Exception):
    """The NLP stays interpreted: no C compiler, or its source over the size limit."""


def max_nlp_source() -> float:
    """The size in bytes above which an NLP's source is not compiled."""
    return float(os.environ.get("TWINPLAN_MAX_NLP_SOURCE_MB", MAX_NLP_SOURCE_MB)) * 1e6


def cache_dir() -> Path:
    return Path(os.environ.get("TWINPLAN_CACHE", Path.home() / ".cache" / "twinplan"))


def compiler() -> str | None:
    """The C compiler to use: ``$CC``, else gcc, else cc; None when there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def shared_library(sources: list[Path], stem: str, cc: str, flags=FLAGS) -> tuple[Path, bool]:
    """The cached library built from ``sources`` (compiled side by side, largest first, then
    linked), and whether this call built it."""
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.read_bytes())
    digest.update(" ".join((cc, *flags)).encode())
    target = cache_dir() / f"{stem}_{digest.hexdigest()[:16]}.so"
    if target.exists():
        return target, False
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process may be building the same library
        if target.exists():
            return target, False
        partial = target.with_suffix(f".{os.getpid()}.partial")
        objects = [s.with_suffix(".o") for s in sources]
        try:
            order = sorted(range(len(sources)), key=lambda i: -sources[i].stat().st_size)
            with ThreadPoolExecutor(max(1, min(len(sources), len(os.sched_getaffinity(0))))) \
                    as pool:
                list(pool.map(lambda i: subprocess.run(
                    [cc, *flags, "-c", str(sources[i]), "-o", str(objects[i])], check=True,
                    capture_output=True), order))
            subprocess.run([cc, *flags, "-shared", *map(str, objects), "-o", str(partial),
                            "-lm"], check=True, capture_output=True)
            os.replace(partial, target)
        finally:
            partial.unlink(missing_ok=True)
    return target, True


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
        target, _ = shared_library([source], f.name(), cc)
    return ca.external(f.name(), str(target))


# libraries built or found in this process, by the NLP's key, cache directory and size limit
_LIBRARIES: dict[tuple[str, str, float], Path] = {}


def nlp_key(functions: ca.Function, plugin: str, options: dict) -> str:
    """A key for the code an ``nlpsol`` of ``plugin`` generates from the NLP ``functions``
    (x, p) -> (f, g) with ``options``: the serialized graph and the options that shape the
    generated functions (the solver's own ``<plugin>.*`` settings, but for IPOPT's Hessian
    approximation, and the iteration callback do not)."""
    shaping = {k: v for k, v in options.items()
               if ("." not in k and k != "iteration_callback")
               or k == "ipopt.hessian_approximation"}  # without an exact Hessian, none is made
    digest = hashlib.sha256(functions.serialize().encode())
    digest.update(f"{plugin} {sorted(shaping.items())!r}".encode())
    return digest.hexdigest()


def nlp_sources(solver: ca.Function, directory: Path) -> list[Path]:
    """The C source of the NLP of ``solver`` (an ``nlpsol``) and of each function it evaluates,
    one file each in ``directory``: what ``generate_dependencies`` writes as one file."""
    sources = []
    for f in [solver.oracle(), *map(solver.get_function, solver.get_function())]:
        gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
        gen.add(f)
        gen.generate(str(directory) + os.sep)
        sources.append(directory / f"{f.name()}.c")
    return sources


def compiled_nlp(solver: ca.Function, plugin: str, options: dict,
                 key: str | None = None) -> tuple[ca.Function, bool]:
    """A solver like ``solver`` whose NLP functions (objective, constraints, gradient,
    Jacobian, Lagrangian Hessian) run as native code, and whether the library had to be built.
    NLPs that differ only in bounds and initial guess share one library. Raises
    ``NotCompiled`` (the caller keeps ``solver``) without a compiler or when the generated
    source is over ``max_nlp_source()``. ``key`` (``nlp_key``): where this process compiled
    the same NLP before, its library is loaded without generating the source again."""
    cc = compiler()
    if cc is None:
        raise NotCompiled("no C compiler found")
    memo = (key, str(cache_dir()), max_nlp_source()) if key is not None else None
    known = _LIBRARIES.get(memo) if memo is not None else None
    if known is not None and known.exists():
        return ca.nlpsol(solver.name(), plugin, str(known), options), False
    with tempfile.TemporaryDirectory() as tmp:
        sources = nlp_sources(solver, Path(tmp))
        size = sum(s.stat().st_size for s in sources)
        if size > max_nlp_source():
            raise NotCompiled(f"its generated C is {size / 1e6:.0f} MB, over the "
                              f"{max_nlp_source() / 1e6:g} MB limit "
                              "($TWINPLAN_MAX_NLP_SOURCE_MB)")
        target, built = shared_library(sources, "nlp", cc, NLP_FLAGS)
    if memo is not None:
        _LIBRARIES[memo] = target
    return ca.nlpsol(solver.name(), plugin, str(target), options), built
