"""CasADi functions compiled to a shared library with the machine's C compiler, kept on
disk by the hash of their C code: the same model compiles once per machine, not once per
run, and a second solve in one process loads nothing again.

A library is compiled under ``<hash>.<pid>.part`` and renamed; a part whose process is
gone (killed while compiling) is removed by the next compile, and a cached library that is
not whole (cut by a full disk, emptied, overwritten) is compiled again, not loaded."""

from __future__ import annotations

import concurrent.futures
import fcntl
import hashlib
import os
import re
import shutil
import struct
import subprocess
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import casadi as ca

from mgflow.errors import EnvironmentFaultError
from mgflow.periodic import lanes

_LOADED: dict[tuple[str, str], ca.Function] = {}
# -O1: half the compile of -O2 on these straight-line functions (pss_3dg 26 -> 14 s), the
# same speed of a period to within 8 %. -ffp-contract=off: no a * b + c fused into one
# rounding where the target has FMA (the lanes' vector code, ``lanes``), so that every
# function rounds as CasADi's virtual machine does.
FLAGS = ("-O1", "-ffp-contract=off", "-shared", "-fPIC")
# $MGFLOW_COMPILE_OPT replaces -O1 for a caller whose runs are short (the tests): -O0 compiles
# the block tangent about 4x faster and evaluates it about 3.5x slower. IEEE arithmetic either
# way (no -ffast-math), so the values are the same; the flags are part of a library's hash.
OPT_LEVELS = ("-O0", "-O1", "-O2")
# $MGFLOW_COMPILE_OPT=vm: no compiler at all, for a caller that evaluates a map a few times
# (the tests of maps built for one solve): each function is evaluated by CasADi's virtual
# machine, about 2-3.5x slower than -O0's library and the same values (its operations in the
# generated C's order), and saved as CasADi's serialization (Function.save) under the hash of
# that text, for the worker processes that load it as they load a library.
VM = "vm"


def cache_dir() -> Path:
    """$MGFLOW_CACHE_DIR, else the user's cache directory."""
    given = os.environ.get("MGFLOW_CACHE_DIR")
    base = Path(given) if given else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mgflow"
    return base / "compiled"


def compiler_flags() -> tuple[str, ...]:
    """FLAGS, with $MGFLOW_COMPILE_OPT's level in place of -O1 when it names one of
    OPT_LEVELS, (VM,) when it names VM; an EnvironmentFaultError for any other value."""
    level = os.environ.get("MGFLOW_COMPILE_OPT", FLAGS[0])
    if level == VM:
        return (VM,)
    if level not in OPT_LEVELS:
        raise EnvironmentFaultError(
            f"MGFLOW_COMPILE_OPT: expected one of {', '.join((*OPT_LEVELS, VM))}, got {level!r}"
        )
    return (level, *FLAGS[1:])


def ready_cache() -> Path:
    """The cache directory, made, without the parts of dead compiles; or an
    EnvironmentFaultError that says which directory and how to choose another."""
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentFaultError(
            f"the compile cache {directory} cannot be made ({exc.strerror or exc}): set MGFLOW_CACHE_DIR to a "
            "writable directory"
        ) from None
    for part in directory.glob("*.part"):
        pid = part.name.split(".")[-2]  # <hash>.<pid>.part
        if re.fullmatch(r"[0-9]+", pid) and not _alive(int(pid)):
            part.unlink(missing_ok=True)
    return directory


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return pid > 0


def compile_functions(
    functions: list[ca.Function],
    on_compile: Callable[[], None] | None = None,
    bodies: Mapping[str, str] | None = None,
) -> tuple[dict[str, ca.Function], dict[str, Path], bool]:
    """The functions, compiled (name -> function), their libraries (name -> path, for
    workers that load them) and whether a compiler ran (``on_compile`` is called before it
    runs, to say so). ``bodies``: C bodies written in place of CasADi's for the functions
    they name wherever the code calls them (``lanes.replaced``). Each function
    is its own library, so that the compiler runs on as many cores as there are (the block
    tangent, the largest, first) and a change to one recompiles that one alone."""
    directory, flags = ready_cache(), compiler_flags()
    if flags == (VM,):
        return _saved(functions, directory)
    with tempfile.TemporaryDirectory(prefix="mgflow-") as tmp:
        targets, sources, missing = {}, {}, []
        for function in functions:
            source = Path(tmp, f"{function.name()}.c")
            generator = ca.CodeGenerator(source.name, {"with_header": False})
            generator.add(function)
            generator.generate(tmp + os.sep)
            code = source.read_bytes()
            for name, body in (bodies or {}).items():
                code = lanes.replaced(code.decode(), name, body).encode()
            source.write_bytes(code)
            digest = hashlib.sha256(code + " ".join(flags).encode()).hexdigest()[:24]
            targets[function.name()], sources[function.name()] = directory / f"{digest}.so", source
            if not _whole(targets[function.name()]):
                missing.append((len(code), source, targets[function.name()]))
        missing.sort(key=lambda item: -item[0])
        if missing and on_compile is not None:
            on_compile()
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(lambda item: _compile(item[1], item[2], flags), missing))
        compiled = {target for _, _, target in missing}
        loaded = {}
        for function in functions:
            name, target = function.name(), targets[function.name()]
            try:
                loaded[name] = load_library(name, target)
            except RuntimeError as exc:  # a cached file whole in size but not a library
                if target in compiled:
                    raise EnvironmentFaultError(f"the compiled period map {target} does not load: {exc}") from None
                _compile(sources[name], target, flags, again=True)
                compiled.add(target)
                loaded[name] = load_library(name, target)
    return loaded, targets, bool(compiled)


def _saved(functions: list[ca.Function], directory: Path) -> tuple[dict[str, ca.Function], dict[str, Path], bool]:
    """``compile_functions`` for the VM: the functions themselves, and their serializations
    saved in ``directory``; True, as nothing came from an earlier run."""
    paths = {}
    for function in functions:
        digest = hashlib.sha256(function.serialize().encode()).hexdigest()[:24]
        target = directory / f"{digest}.casadi"
        if not _whole(target):
            partial = target.with_suffix(f".{os.getpid()}.part")
            function.save(str(partial))
            partial.replace(target)
        paths[function.name()] = target
    return {function.name(): function for function in functions}, paths, True


def load_library(name: str, path: Path) -> ca.Function:
    """A compiled function from its library (a VM's function from its serialization),
    loaded once a process."""
    key = (str(path), name)
    if key not in _LOADED:
        _LOADED[key] = ca.Function.load(key[0]) if path.suffix == ".casadi" else ca.external(name, key[0])
    return _LOADED[key]


def _compile(source: Path, target: Path, flags: tuple[str, ...], again: bool = False) -> None:
    """The library ``target`` from ``source``, unless another process made it meanwhile
    (``again``: even then, the file there being damaged)."""
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        raise EnvironmentFaultError(
            f"mgflow pss compiles its period map with a C compiler; {compiler!r} is not on PATH"
        )
    # One process compiles a library at a time (two runs, or a test run's workers, wanting the
    # same map): the others wait for it and take the finished file.
    with open(target.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not again and _whole(target):
            return
        # Written beside the target and renamed, so that a run killed while compiling leaves no
        # truncated library for the next one to load.
        partial = target.with_suffix(f".{os.getpid()}.part")
        result = subprocess.run(
            [compiler, *flags, "-o", str(partial), str(source), "-lm"], capture_output=True, text=True, check=False
        )
        if result.returncode != 0:
            raise EnvironmentFaultError(f"{compiler} could not compile the period map: {result.stderr.strip()[:2000]}")
        partial.replace(target)


def _whole(library: Path) -> bool:
    """Whether a library file is all there. An ELF file ends with its section header table:
    a file cut short is shorter than where the table ends (and one cut inside its segments
    would load, then fault when a cut page is touched). Another format is whole when not empty."""
    try:
        with library.open("rb") as handle:
            head = handle.read(64)
            size = os.fstat(handle.fileno()).st_size
    except OSError:
        return False
    if len(head) < 64:  # shorter than any library's header
        return False
    if head[:4] != b"\x7fELF":
        return True  # another format: its load says
    order = "<" if head[5] == 1 else ">"
    # e_shoff, then e_shentsize and e_shnum: where the section header table is (64 or 32 bits)
    word, at_offset, at_sizes = ("Q", 0x28, 0x3A) if head[4] == 2 else ("I", 0x20, 0x2E)
    (table,) = struct.unpack_from(order + word, head, at_offset)
    entry, count = struct.unpack_from(order + "HH", head, at_sizes)
    return bool(table) and size >= table + entry * count
