"""C code for casadi Functions: generated, compiled once per source, cached on disk, loaded.

A set of casadi Functions is written out as one C file (``casadi.CodeGenerator``); the shared
library built from it is named by ``sha256(source, casadi version, compiler, flags)``, so the
key covers the problem (model, horizon, weights, solver options: they are all in the source)
and a second construction of the same problem loads the cached library instead of compiling.

* cache: ``$DECENTRAL_CACHE/mpc`` (default ``$XDG_CACHE_HOME/decentral/mpc``, else
  ``~/.cache/decentral/mpc``);
* compiler: ``$DECENTRAL_CC``, else ``$CC``, else ``gcc``; flags :data:`DEFAULT_FLAGS`
  or ``$DECENTRAL_MPC_CFLAGS`` (space separated);
* concurrency: each process compiles into its own temporary file in the cache directory and
  renames it into place (atomic on one file system), so parallel workers never load a
  half-written library; the loser of a race just replaces an identical file.

:func:`load` returns :class:`CompiledFunction` objects (``ctypes`` calls of casadi's C API:
no casadi call overhead), or raises :class:`CompileError` -- the caller falls back to the
interpreted Functions and says so once (:func:`notice`).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

#: optimisation flags (-O1: compiles 3x faster than -O3 and runs as fast, the QP solver
#: being precompiled); ``CASADI_MAX_NUM_THREADS`` lets several controllers of one shape in a
#: process each check out their own solver memory
DEFAULT_FLAGS = ("-O1",)
_BASE_FLAGS = ("-fPIC", "-shared", "-Wl,-Bsymbolic", "-DCASADI_MAX_NUM_THREADS=64")
_CASADI_DIR = Path(ca.__file__).parent
_issued: set[str] = set()


class CompileError(RuntimeError):
    """No C compiler, or the generated code did not compile or load."""


class CompiledMPCWarning(RuntimeWarning):
    """The compiled MPC path is unavailable: the interpreted casadi path runs instead."""


def notice(message: str) -> None:
    """Warn once per process and message (the one-line fallback notice)."""
    if message not in _issued:
        _issued.add(message)
        warnings.warn(message, CompiledMPCWarning, stacklevel=3)


def cache_dir() -> Path:
    """Where the compiled libraries live (module docstring)."""
    root = os.environ.get("DECENTRAL_CACHE")
    if root:
        return Path(root).expanduser() / "mpc"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "decentral" / "mpc"


def compiler() -> str:
    """The C compiler command: ``$DECENTRAL_CC``, ``$CC`` or ``gcc``."""
    return os.environ.get("DECENTRAL_CC") or os.environ.get("CC") or "gcc"


def flags() -> tuple[str, ...]:
    """Optimisation flags: ``$DECENTRAL_MPC_CFLAGS`` or :data:`DEFAULT_FLAGS`."""
    env = os.environ.get("DECENTRAL_MPC_CFLAGS")
    return tuple(env.split()) if env else DEFAULT_FLAGS


def generate(functions: Sequence[ca.Function], name: str) -> str:
    """The C source of ``functions`` (one file, casadi's C API per function)."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "verbose": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        return (Path(tmp) / f"{name}.c").read_text()


def _link_flags(source: str) -> list[str]:
    """Include and link flags the source needs (the OSQP that casadi ships, statically)."""
    extra = ["-I", str(_CASADI_DIR / "include")]
    if "osqp/osqp.h" in source:
        archive = _CASADI_DIR / "libosqpstatic.a"
        if not archive.exists():
            raise CompileError(f"OSQP library {archive} not found")
        extra.append(str(archive))
    return [*extra, "-lm"]


def library(functions: Sequence[ca.Function], name: str) -> tuple[Path, bool]:
    """``(path, compiled_now)``: the cached shared library of ``functions``, compiled first
    when it is not in the cache; :class:`CompileError` when that fails."""
    try:
        source = generate(functions, name)
    except Exception as error:  # a plug-in without code generation
        raise CompileError(f"casadi cannot generate C code for {name}: {error}") from None
    cc, opt = compiler(), flags()
    key = hashlib.sha256(
        "\0".join([source, ca.__version__, cc, *opt, *_BASE_FLAGS]).encode()
    ).hexdigest()[:20]
    directory = cache_dir()
    path = directory / f"{name}-{key}.so"
    if path.exists():
        return path, False
    if shutil.which(cc) is None:
        raise CompileError(f"no C compiler {cc!r} found")
    directory.mkdir(parents=True, exist_ok=True)
    fd, src = tempfile.mkstemp(prefix=f".{name}-", suffix=".c", dir=directory)
    tmp = src[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as out:
            out.write(source)
        command = [cc, *opt, *_BASE_FLAGS, src, "-o", tmp, *_link_flags(source)]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ["?"])[-1]
            raise CompileError(f"{cc} failed on {name}: {tail}")
        os.replace(tmp, path)  # atomic: other workers see the old state or the whole file
    finally:
        for leftover in (src, tmp):
            if os.path.exists(leftover):
                os.unlink(leftover)
    return path, True


_INT = ctypes.c_longlong  # casadi_int in generated code
_REAL_P = ctypes.POINTER(ctypes.c_double)


class CompiledFunction:
    """One generated function of a loaded library, called through casadi's C API.

    ``f(inputs, outputs)`` reads float64 arrays (one per input, its nonzeros) and writes the
    preallocated output arrays; returns the C function's flag (0: success)."""

    def __init__(self, lib: ctypes.CDLL, f: ca.Function) -> None:
        name = f.name()
        self._f = getattr(lib, name)
        self._f.restype = ctypes.c_int
        self._f.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        sizes = [_INT() for _ in range(4)]
        getattr(lib, f"{name}_work")(*(ctypes.byref(s) for s in sizes))
        n_arg, n_res, n_iw, n_w = (int(s.value) for s in sizes)
        getattr(lib, f"{name}_incref")()
        checkout = getattr(lib, f"{name}_checkout")
        checkout.restype = ctypes.c_int
        self._mem = int(checkout())
        if self._mem < 0:
            raise CompileError(f"{name}: no free memory (too many instances in one process)")
        self._release = getattr(lib, f"{name}_release")
        self._decref = getattr(lib, f"{name}_decref")
        self._arg = (ctypes.c_void_p * max(n_arg, 1))()
        self._res = (ctypes.c_void_p * max(n_res, 1))()
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self.n_in, self.n_out = f.n_in(), f.n_out()
        self._lib = lib  # keep the library loaded while we live

    def __call__(self, inputs: Sequence[np.ndarray], outputs: Sequence[np.ndarray]) -> int:
        arg, res = self._arg, self._res
        for i, x in enumerate(inputs):
            arg[i] = x.ctypes.data
        for i, y in enumerate(outputs):
            res[i] = y.ctypes.data
        return self._f(arg, res, self._iw.ctypes.data, self._w.ctypes.data, self._mem)

    def __del__(self) -> None:
        try:
            self._release(self._mem)
            self._decref()
        except Exception:  # interpreter shutdown
            pass


def load(functions: Sequence[ca.Function], name: str) -> tuple[list[CompiledFunction], bool]:
    """``(compiled functions, compiled_now)`` for ``functions``, from the cache or compiled
    now; :class:`CompileError` when there is no compiler or the build fails."""
    path, fresh = library(functions, name)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as error:
        raise CompileError(f"cannot load {path}: {error}") from None
    return [CompiledFunction(lib, f) for f in functions], fresh
