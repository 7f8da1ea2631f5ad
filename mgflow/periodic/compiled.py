"""CasADi functions compiled to a shared library with the machine's C compiler, kept on
disk by the hash of their C code: the same model compiles once per machine, not once per
run, and a second solve in one process loads nothing again."""

from __future__ import annotations

import concurrent.futures
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from mgflow.errors import EnvironmentFaultError

_LOADED: dict[tuple[str, str], ca.Function] = {}
# -O1: half the compile of -O2 on these straight-line functions (pss_3dg 26 -> 14 s), the
# same speed of a period to within 8 %.
FLAGS = ("-O1", "-shared", "-fPIC")


def cache_dir() -> Path:
    """$MGFLOW_CACHE_DIR, else the user's cache directory."""
    given = os.environ.get("MGFLOW_CACHE_DIR")
    base = Path(given) if given else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mgflow"
    return base / "compiled"


def compile_functions(
    functions: list[ca.Function], on_compile: Callable[[], None] | None = None
) -> tuple[dict[str, ca.Function], dict[str, Path], bool]:
    """The functions, compiled (name -> function), their libraries (name -> path, for
    workers that load them) and whether a compiler ran (``on_compile`` is called before it
    runs, to say so). Each function
    is its own library, so that the compiler runs on as many cores as there are (the block
    tangent, the largest, first) and a change to one recompiles that one alone."""
    with tempfile.TemporaryDirectory(prefix="mgflow-") as tmp:
        targets, missing = {}, []
        for function in functions:
            source = Path(tmp, f"{function.name()}.c")
            generator = ca.CodeGenerator(source.name, {"with_header": False})
            generator.add(function)
            generator.generate(tmp + os.sep)
            code = source.read_bytes()
            digest = hashlib.sha256(code + " ".join(FLAGS).encode()).hexdigest()[:24]
            targets[function.name()] = cache_dir() / f"{digest}.so"
            if not targets[function.name()].exists():
                missing.append((len(code), source, targets[function.name()]))
        missing.sort(key=lambda item: -item[0])
        if missing and on_compile is not None:
            on_compile()
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(lambda item: _compile(item[1], item[2]), missing))
    loaded = {}
    for function in functions:
        loaded[function.name()] = load_library(function.name(), targets[function.name()])
    return loaded, targets, bool(missing)


def load_library(name: str, path: Path) -> ca.Function:
    """A compiled function from its library, loaded once a process."""
    key = (str(path), name)
    if key not in _LOADED:
        _LOADED[key] = ca.external(name, key[0])
    return _LOADED[key]


def _compile(source: Path, target: Path) -> None:
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        raise EnvironmentFaultError(
            f"mgflow pss compiles its period map with a C compiler; {compiler!r} is not on PATH"
        )
    target.parent.mkdir(parents=True, exist_ok=True)
    # Written beside the target and renamed, so that a run killed while compiling leaves no
    # truncated library for the next one to load.
    partial = target.with_suffix(f".{os.getpid()}.part")
    result = subprocess.run(
        [compiler, *FLAGS, "-o", str(partial), str(source), "-lm"], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        raise EnvironmentFaultError(f"{compiler} could not compile the period map: {result.stderr.strip()[:2000]}")
    partial.replace(target)
