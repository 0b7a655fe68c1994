"""Compile and run the exported C controller: a batch driver and a ctypes wrapper.

The compiler is the system ``cc`` (or ``$CC``), always with
:data:`STRICT_FLAGS` (``-std=c99 -Wall -Wextra -Werror -pedantic -O2``), so
whatever runs here also compiles cleanly for a strict embedded toolchain.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._errors import ParameterError, QuietloopError, invalid
from ._codegen import CExport

__all__ = ["STRICT_FLAGS", "CompileError", "NativeController", "bench_driver", "compile_c",
           "compile_driver", "find_cc", "run_driver"]

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


class CompileError(QuietloopError, RuntimeError):
    """The C compiler is missing or rejected the code."""


def find_cc(cc: str | None = None) -> str | None:
    """Path of the C compiler (``cc``, ``$CC`` or the given one), None if absent."""
    return shutil.which(cc or os.environ.get("CC", "cc"))


def compile_c(sources: Sequence[str | Path], output: str | Path, shared: bool = False,
              include_dirs: Sequence[str | Path] = (), cc: str | None = None) -> Path:
    """Compile C sources with :data:`STRICT_FLAGS` (and ``-lm``).

    Parameters
    ----------
    sources : sequence of path
    output : path
        Executable, or shared library when ``shared``.
    shared : bool, optional
        Build a shared library (``-shared -fPIC``) for :class:`NativeController`.
    include_dirs : sequence of path, optional
    cc : str, optional
        Compiler (default ``$CC`` or ``cc``).

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    CompileError
        If there is no compiler or it fails (its messages are included).
    """
    exe = find_cc(cc)
    if exe is None:
        raise CompileError(f"no C compiler found (looked for {cc or os.environ.get('CC', 'cc')!r}). "
                           "Fix: install gcc or clang, or set CC.")
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = [exe, *STRICT_FLAGS, *(["-shared", "-fPIC"] if shared else []),
           *[f"-I{d}" for d in include_dirs], *[str(s) for s in sources], "-o", str(output), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompileError(f"{' '.join(cmd)} failed with exit code {proc.returncode}:\n"
                           f"{proc.stderr.strip()}\nFix: report this as a bug of the C export.")
    return output


_DRIVER = r"""/* Batch driver for the quietloop controller @NAME@ (tests and benchmarks). */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "@NAME@.h"

static @NAME@_state st;

int main(int argc, char **argv)
{
    FILE *fin;
    double *y;
    long n, k, r, repeat;
    if (argc != 4) {
        fprintf(stderr, "usage: %s run IN OUT | bench IN REPEAT\n", argv[0]);
        return 2;
    }
    fin = fopen(argv[2], "rb");
    if (fin == NULL) {
        perror(argv[2]);
        return 2;
    }
    fseek(fin, 0L, SEEK_END);
    n = ftell(fin) / (long)sizeof(double);
    fseek(fin, 0L, SEEK_SET);
    y = (double *)malloc((size_t)n * sizeof(double) + 1u);
    if (y == NULL || fread(y, sizeof(double), (size_t)n, fin) != (size_t)n) {
        fprintf(stderr, "cannot read %ld samples from %s\n", n, argv[2]);
        return 2;
    }
    fclose(fin);
    @NAME@_init(&st);
    if (argv[1][0] == 'r') {
        FILE *fout;
        double *out = (double *)malloc(2u * (size_t)n * sizeof(double) + 1u);
        if (out == NULL) return 2;
        for (k = 0; k < n; ++k) {
            out[k] = (double)@NAME@_step(&st, (@NAME@_real)y[k]);
            out[n + k] = (double)@NAME@_flags(&st);
        }
        fout = fopen(argv[3], "wb");
        if (fout == NULL || fwrite(out, sizeof(double), 2u * (size_t)n, fout) != 2u * (size_t)n) {
            fprintf(stderr, "cannot write %s\n", argv[3]);
            return 2;
        }
        fclose(fout);
        free(out);
        printf("bad_count %lu\nstate_size %lu\n", @NAME@_bad_count(&st),
               (unsigned long)@NAME@_state_size());
    } else {
        clock_t t0, t1;
        double acc = 0.0;
        repeat = atol(argv[3]);
        t0 = clock();
        for (r = 0; r < repeat; ++r) {
            @NAME@_reset(&st);
            for (k = 0; k < n; ++k) acc += (double)@NAME@_step(&st, (@NAME@_real)y[k]);
        }
        t1 = clock();
        printf("ns_per_sample %.6g\nchecksum %.17g\nstate_size %lu\n",
               1e9 * (double)(t1 - t0) / (double)CLOCKS_PER_SEC / ((double)n * (double)repeat),
               acc, (unsigned long)@NAME@_state_size());
    }
    free(y);
    return 0;
}
"""


def compile_driver(export: CExport, build_dir: str | Path, cc: str | None = None) -> Path:
    """Build the batch driver ``BUILD_DIR/NAME_driver`` for an export.

    Parameters
    ----------
    export : CExport
        The exported C files.
    build_dir : path
        Folder for the executable.
    cc : str, optional
        C compiler (default: the first of ``cc``, ``gcc``, ``clang`` found).

    The driver runs ``run IN OUT`` (IN: float64 samples; OUT: float64 ``u``
    then the flags, one per sample) or ``bench IN REPEAT`` (prints
    ``ns_per_sample``).

    Returns
    -------
    Path
        The executable.
    """
    build = Path(build_dir)
    build.mkdir(parents=True, exist_ok=True)
    src = build / f"{export.name}_driver.c"
    src.write_text(_DRIVER.replace("@NAME@", export.name))
    return compile_c([src, export.source], build / f"{export.name}_driver",
                     include_dirs=[export.header.parent], cc=cc)


def _summary(text: str) -> dict[str, float]:
    out = {}
    for line in text.splitlines():
        key, _, val = line.partition(" ")
        out[key] = float(val)
    return out


def run_driver(executable: str | Path, y: Any, workdir: str | Path) -> tuple[np.ndarray, np.ndarray,
                                                                              dict[str, float]]:
    """Feed samples through the compiled driver.

    Parameters
    ----------
    executable : path
        The driver built by :func:`compile_driver`.
    y : array_like
        The measured samples.
    workdir : path
        Folder for the input and output files.

    Returns
    -------
    u : ndarray
    flags : ndarray of int
    summary : dict
        ``bad_count`` and ``state_size`` (bytes of the C state struct).
    """
    work = Path(workdir)
    ys = np.ascontiguousarray(np.asarray(y, dtype="<f8").reshape(-1))
    fin, fout = work / "driver_in.bin", work / "driver_out.bin"
    ys.tofile(fin)
    proc = subprocess.run([str(executable), "run", str(fin), str(fout)], capture_output=True,
                          text=True, check=False)
    if proc.returncode != 0:
        raise CompileError(f"driver {executable} failed ({proc.returncode}): {proc.stderr}")
    out = np.fromfile(fout, dtype="<f8")
    return out[: ys.size], out[ys.size:].astype(np.int64), _summary(proc.stdout)


def bench_driver(executable: str | Path, y: Any, repeat: int, workdir: str | Path) -> dict[str, float]:
    """Time ``repeat`` passes over the samples in C; returns ``ns_per_sample``, ``state_size``."""
    work = Path(workdir)
    fin = work / "bench_in.bin"
    np.ascontiguousarray(np.asarray(y, dtype="<f8").reshape(-1)).tofile(fin)
    proc = subprocess.run([str(executable), "bench", str(fin), str(int(repeat))],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompileError(f"driver {executable} failed ({proc.returncode}): {proc.stderr}")
    return _summary(proc.stdout)


class NativeController:
    """The compiled C controller, stepped from Python through ctypes.

    Same interface as :class:`~quietloop.deploy.DiscreteController` for
    :func:`~quietloop.deploy.simulate_sampled`: ``step``, ``reset``, ``ts``,
    ``flags``, ``bad_count``.

    Parameters
    ----------
    export : CExport
        What :func:`~quietloop.deploy.export_c` wrote.
    build_dir : path
        Folder for the shared library.
    cc : str, optional
        Compiler.
    """

    def __init__(self, export: CExport, build_dir: str | Path, cc: str | None = None) -> None:
        if not isinstance(export, CExport):
            raise ParameterError(invalid("export", type(export).__name__, "is not a CExport",
                                         "pass the result of export_c(...)"))
        self.export = export
        suffix = ".dylib" if sys.platform == "darwin" else ".so"
        lib_path = compile_c([export.source], Path(build_dir) / f"lib{export.name}{suffix}",
                             shared=True, cc=cc)
        self._lib = ctypes.CDLL(str(lib_path.resolve()))
        real = ctypes.c_float if export.precision == "float" else ctypes.c_double
        n = export.name
        self._step = getattr(self._lib, f"{n}_step")
        self._step.restype = real
        self._step.argtypes = [ctypes.c_void_p, real]
        for fn, res in (("reset", None), ("init", None), ("flags", ctypes.c_uint),
                        ("bad_count", ctypes.c_ulong)):
            f = getattr(self._lib, f"{n}_{fn}")
            f.restype = res
            f.argtypes = [ctypes.c_void_p]
        size_fn = getattr(self._lib, f"{n}_state_size")
        size_fn.restype = ctypes.c_size_t
        self.state_bytes = int(size_fn())
        self._state = ctypes.create_string_buffer(self.state_bytes)
        self._ptr = ctypes.cast(self._state, ctypes.c_void_p)
        getattr(self._lib, f"{n}_init")(self._ptr)

    @property
    def ts(self) -> float:
        """Sample time in seconds."""
        return self.export.ts

    @property
    def flags(self) -> int:
        """Flags of the last step."""
        return int(getattr(self._lib, f"{self.export.name}_flags")(self._ptr))

    @property
    def bad_count(self) -> int:
        """Bad samples since the last reset."""
        return int(getattr(self._lib, f"{self.export.name}_bad_count")(self._ptr))

    def reset(self) -> None:
        """``NAME_reset``."""
        getattr(self._lib, f"{self.export.name}_reset")(self._ptr)

    def step(self, y: float) -> float:
        """``NAME_step``: one sample in, ``u`` out.

        Parameters
        ----------
        y : float
            The measured sample.
        """
        return float(self._step(self._ptr, y))

    def __repr__(self) -> str:
        return f"NativeController({self.export.name!r}, {self.export.precision}, ts={self.ts:g})"
