"""The numerical code paths of a run, chosen when ``xdimlib`` is imported, before numpy and torch load.

A seeded run is bit-identical across x86-64 CPUs only if every library takes the same code path on
each of them; left alone, each picks its own by the CPU's instruction set. Measured on an AVX-512
Xeon: MKL's gemm and its vector maths (``torch.tanh``, ``exp``, ``sin`` go through MKL's VML) give
other bits on their AVX-512 branch than on their AVX2 one, and numpy's float64 ``exp`` and ``log``
other bits on its X86_V4 (AVX-512) loops than on its X86_V3 (AVX2) ones. ATen's own kernels give the
same bits at ``avx2`` and ``avx512`` and other ones at ``default``. So the *portable* paths
(``PORTABLE_PATHS``) pin every library to its AVX2 code, which every x86-64 CPU with AVX2 and FMA
runs alike (glibc's libm picks its FMA variants on all of them, and MuJoCo has no CPU dispatch).
What then holds: the same bits on any such CPU with the same software (``requirements.lock``,
the same glibc), one thread per run (``PPOConfig.torch_threads``, ``OPENBLAS_NUM_THREADS``).

``XDIM_NUMERICS=native`` keeps the machine's own paths (faster on AVX-512, bit-identical only on one
machine); on a CPU without AVX2 and FMA, or another architecture, the paths stay native with one
line saying so. Where the environment asks for another path, one line names it and it is overridden.
:func:`record` is what config.json and every table's provenance say; :func:`label` is part of every
run's cache key, so that runs made on native paths never stand in for portable ones.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

PORTABLE_PATHS = {
    "MKL_CBWR": "AVX2",  # MKL's gemm and VML on their AVX2 branch (conditional numerical reproducibility)
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",  # ATen's vectorised kernels
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "NPY_ENABLE_CPU_FEATURES": "X86_V3",  # numpy's dispatched loops up to AVX2 (read when numpy is imported)
    "OPENBLAS_CORETYPE": "Haswell",  # the AVX2 kernels of numpy's and scipy's OpenBLAS
    "OPENBLAS_NUM_THREADS": "1",
}
"""The environment that pins each library to its AVX2 code path (read when each library loads)."""
CLEARED = ("NPY_DISABLE_CPU_FEATURES", "DNNL_MAX_CPU_ISA")
"""Variables that would contradict ``PORTABLE_PATHS`` (numpy refuses both of its lists at once; oneDNN's old name)."""

MODES = ("portable", "native")
PORTABLE_LABEL = "portable-x86-64-avx2"
MKL_BRANCHES = {1: "off", 2: "auto", 3: "compatible", 4: "sse2", 6: "ssse3", 7: "sse4_1", 8: "sse4_2", 9: "avx",
                10: "avx2", 12: "avx512", 14: "avx512_e1", 15: "avx512_e2", 16: "avx512_e3", 17: "avx512_e4",
                18: "avx512_e5", 19: "avx10"}
"""MKL's ``MKL_CBWR_*`` branch numbers (mkl_cbwr.h), as ``mkl_serv_cbwr_get`` returns them."""

_state: dict = {"mode": "native", "reason": "xdimlib.core.numerics.choose() not called"}


def mode_asked() -> str:
    """``XDIM_NUMERICS`` (default ``portable``), checked: a value outside ``MODES`` is one line and exit status 2."""
    asked = os.environ.get("XDIM_NUMERICS", "portable")
    if asked not in MODES:
        print(f"xdimlib: XDIM_NUMERICS={asked!r} is not one of {', '.join(MODES)}", file=sys.stderr)
        raise SystemExit(2)
    return asked


def cpu_flags() -> list[str] | None:
    """The CPU's feature flags (Linux's /proc/cpuinfo), or None where they are not known."""
    try:
        return next(line.split(":", 1)[1].split() for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("flags"))
    except (OSError, StopIteration):
        return None


def missing_features() -> str | None:
    """Why this CPU cannot take the portable paths (not x86-64, no AVX2 or FMA), or None."""
    arch = platform.machine().lower()
    if arch not in ("x86_64", "amd64"):
        return f"the CPU is {arch}, not x86-64"
    flags = cpu_flags()
    if flags is None:
        return "the CPU's instruction sets are unknown (no /proc/cpuinfo)"
    lacking = [f for f in ("avx2", "fma") if f not in flags]
    return f"the CPU lacks {' and '.join(lacking).upper()}" if lacking else None


def choose() -> None:
    """Set the portable paths in the environment (``xdimlib/__init__`` calls this before numpy and torch load)."""
    mode = mode_asked()
    if mode == "native":
        _state.update(mode="native", reason="XDIM_NUMERICS=native")
        return
    missing = missing_features()
    if missing:
        _state.update(mode="native", reason=missing)
        print(f"xdimlib: {missing}, so the numerical code paths stay the machine's own: a seeded run repeats "
              "bit for bit on this machine and agrees with other machines only within noise", file=sys.stderr)
        return
    overridden = [f"{k}={os.environ[k]}" for k, v in PORTABLE_PATHS.items() if os.environ.get(k, v) != v]
    overridden += [f"{k}={os.environ.pop(k)}" for k in CLEARED if k in os.environ]
    os.environ.update(PORTABLE_PATHS)
    _state.update(mode="portable", reason="")
    if overridden:
        print(f"xdimlib: {', '.join(overridden)} overridden by the portable code paths (the same bits on any "
              "x86-64 CPU with AVX2); XDIM_NUMERICS=native keeps the environment's", file=sys.stderr)


def mkl_branch() -> str:
    """The code branch MKL runs (``mkl_serv_cbwr_get`` of torch's MKL), or 'unknown'."""
    import ctypes

    import torch
    try:
        get = ctypes.CDLL(str(Path(torch.__file__).parent / "lib" / "libtorch_cpu.so")).mkl_serv_cbwr_get
    except (OSError, AttributeError):
        return "unknown"
    get.restype, get.argtypes = ctypes.c_int, [ctypes.c_int]
    branch = get(-1)  # MKL_CBWR_ALL
    return MKL_BRANCHES.get(branch & 0xFFFF, str(branch)) + (",strict" if branch & 0x10000 else "")


def numpy_top_features() -> str:
    """The highest x86 feature group numpy's dispatched loops use in this process."""
    from numpy._core._multiarray_umath import __cpu_features__ as features
    groups = [g for g in ("X86_V2", "X86_V3", "X86_V4") if features.get(g)]
    return groups[-1] if groups else "baseline"


def verify() -> None:
    """After numpy and torch load: check the portable paths hold in this process; where one does not (a library
    imported before xdimlib), say which in one line and count the process as native."""
    if _state["mode"] != "portable":
        return
    import torch
    capability, loops, branch = torch.backends.cpu.get_cpu_capability(), numpy_top_features(), mkl_branch()
    late = [name for name, bad in ((f"torch (CPU capability {capability})", capability != "AVX2"),
                                   (f"numpy (loops up to {loops})", loops != "X86_V3"),
                                   (f"MKL (branch {branch})", branch not in ("avx2", "unknown"))) if bad]
    if late:
        _state.update(mode="native", reason=f"{' and '.join(late)} loaded before xdimlib")
        print(f"xdimlib: {_state['reason']}, so this process runs the machine's own code paths and its seeded "
              "runs are not portable: import xdimlib before numpy and torch", file=sys.stderr)


def label() -> str:
    """The numerics part of a run's cache key: ``PORTABLE_LABEL``, or 'native' (bits of this machine only)."""
    return PORTABLE_LABEL if _state["mode"] == "portable" else "native"


def record() -> dict[str, str]:
    """What config.json and the tables' provenance say of the code paths this process runs."""
    import torch
    return {"numerics": label(), **({"why": _state["reason"]} if _state["reason"] else {}),
            "mkl_branch": mkl_branch(), "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "numpy_features": numpy_top_features()}
