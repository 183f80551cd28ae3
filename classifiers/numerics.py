"""MKL's floating-point mode: whether a run's figures can reproduce on another machine.

Torch's matrix products run in MKL, which picks its kernels for the CPU it finds; kernels
that sum in another order differ in the last bits. Training an agent by RL amplifies such
bits: the same seed trained other agents on two machines, and on one CPU two of MKL's code
paths train different PPO models (measured, docs/benchmark-notes.md). In MKL's compatible
mode (its conditional numerical reproducibility, ``MKL_CBWR`` ``COMPATIBLE``) MKL documents
the same results on every Intel or compatible CPU, given a fixed number of threads, which
every training here sets. MKL reads the variable once, at its first call, so the mode must
be asked for before the process computes anything with torch.
"""

from __future__ import annotations

import ctypes
import os
import platform
from pathlib import Path

import torch

VARIABLE = "MKL_CBWR"
COMPATIBLE = "COMPATIBLE"
# MKL's branch codes (mkl_cbwr.h), as its mode getter returns them
_BRANCHES = {0: "OFF", 1: "OFF", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3",
             7: "SSE4_1", 8: "SSE4_2", 9: "AVX", 10: "AVX2", 12: "AVX512"}  # fmt: skip
_BRANCH = 1  # MKL_CBWR_BRANCH: ask for the code branch


def mkl_mode() -> str | None:
    """The mode MKL runs in (``"COMPATIBLE"``, ``"AUTO"``, ``"OFF"``, ...), read back from
    torch's MKL; the first read fixes it, as a first call would. None where torch's build
    exports no mode getter (a build without MKL)."""
    libraries = sorted(Path(torch.__file__).parent.joinpath("lib").glob("libtorch_cpu.*"))
    try:
        # the service-layer getter behind mkl_cbwr_get: torch's MKL exports no other
        get = ctypes.CDLL(str(libraries[0])).mkl_serv_cbwr_get
    except (IndexError, OSError, AttributeError):
        return None
    get.restype, get.argtypes = ctypes.c_int, [ctypes.c_int]
    code = get(_BRANCH)
    return _BRANCHES.get(code, f"branch {code}")


def compatible_mkl() -> str | None:
    """Ask MKL for its compatible mode, unless ``MKL_CBWR`` is set already, and return the
    mode in force for the rest of the process. Where MKL has run already it keeps the mode it
    started in, and the mode returned says so. The variable is restored, so processes started
    afterwards choose their own mode.
    """
    saved = os.environ.get(VARIABLE)
    os.environ.setdefault(VARIABLE, COMPATIBLE)
    try:
        torch.ones(64, 64) @ torch.ones(64, 64)  # MKL's first call reads the variable
        return mkl_mode()
    finally:
        if saved is None:
            os.environ.pop(VARIABLE, None)


def caveat(mode: str | None) -> str | None:
    """A line for a run whose mode is not the compatible one (None when it is)."""
    if mode == COMPATIBLE:
        return None
    return (
        f"numerics: MKL runs in mode {mode}, not {COMPATIBLE} ({VARIABLE} set otherwise, or torch "
        "computed before the run started): the RL agents may train otherwise on another CPU; "
        f"set {VARIABLE}={COMPATIBLE} before Python starts for figures that reproduce"
    )


def numerics(mode: str | None) -> dict:
    """What decides a run's last bits, recorded beside its figures.

    :param mode: MKL's mode in force (:func:`compatible_mkl`).
    """
    return {
        "mkl_mode": mode,
        "mkl_compatible": mode == COMPATIBLE,
        "torch": torch.__version__,
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpu": _cpu_model(),
        "machine": platform.machine(),
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"
