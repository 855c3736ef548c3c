"""Portable floating point: the same numerical kernels, and so the same bits, on every x86-64 CPU
with AVX2 and FMA.

NumPy, its OpenBLAS, MKL inside torch, oneDNN and torch's own kernels pick their code for the CPU
they run on, so a product or a sum can differ in its last bits from one machine to another. Those
bits do not stay small here: an IK solution that differs in its 16th digit sends RRT-Connect down
another tree, so the same seed plans another guide, and the solver another plan. The
``portable`` profile therefore pins each library to the code of the x86-64-v3 level (AVX2, FMA),
which every CPU of the level runs alike; MKL gets its ``COMPATIBLE`` branch, the one its vendor
states gives the same results on Intel and AMD processors. The variables take effect only in
libraries loaded after they are set, so :func:`apply` runs when ``sharp_mj`` is imported, before
any of them; a variable the caller has set is left as it is. ``SHARP_MJ_NUMERICS=native`` keeps
every library's own choice (faster on some CPUs, reproducible on that machine only).
What this covers, and what it does not, is in docs/reproducibility.md.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass, field

MODES = ("portable", "native")
MODE_VARIABLE = "SHARP_MJ_NUMERICS"
# Which library reads each variable, once, when it is loaded.
READ_BY = {
    "OPENBLAS_CORETYPE": "numpy",  # NumPy's OpenBLAS (SciPy's own reads it too, later)
    "NPY_DISABLE_CPU_FEATURES": "numpy",
    "ATEN_CPU_CAPABILITY": "torch",
    "MKL_CBWR": "torch",
    "ONEDNN_MAX_CPU_ISA": "torch",
}


@dataclass(frozen=True)
class Numerics:
    """The floating-point profile of this process.

    Attributes:
        mode: ``"portable"`` or ``"native"`` (as asked for with ``SHARP_MJ_NUMERICS``).
        applied: Whether the portable variables are in effect: asked for, on an x86-64 CPU with
            AVX2 and FMA, and each variable set before the library that reads it
            (:data:`READ_BY`) was loaded.
        variables: The profile's variables with their values in this process.
        reason: Why the profile is not applied (empty when it is).
        cpu: The CPU's model name.
    """

    mode: str
    applied: bool
    variables: Mapping[str, str] = field(default_factory=dict)
    reason: str = ""
    cpu: str = ""

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready record, for results that say where they are reproducible."""
        return {
            "mode": self.mode,
            "applied": self.applied,
            "reason": self.reason,
            "cpu": self.cpu,
            "variables": dict(self.variables),
        }


def _cpu() -> tuple[str, set[str]]:
    """The CPU's model name and its flags, from ``/proc/cpuinfo`` (empty where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            text = f.read(1 << 16)
    except OSError:
        return platform.processor(), set()
    model, flags = "", set[str]()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and not model:
            model = value.strip()
        elif key.strip() == "flags" and not flags:
            flags = set(value.split())
    return model, flags


def _numpy_avx512_targets() -> str:
    """NumPy's AVX-512 dispatch targets by its version: it names levels from 2.4 on."""
    try:
        version = importlib.metadata.version("numpy")
    except importlib.metadata.PackageNotFoundError:
        return ""
    major, minor = (int(p) for p in version.split(".")[:2])
    if (major, minor) >= (2, 4):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"


def portable_variables(flags: set[str]) -> dict[str, str]:
    """The variables of the portable profile for a CPU with ``flags`` (its ``/proc/cpuinfo``
    flags); empty where the CPU lacks AVX2 or FMA, whose kernels it could not run."""
    if not {"avx2", "fma"} <= flags:
        return {}
    variables = {
        "OPENBLAS_CORETYPE": "Haswell",  # NumPy's and SciPy's OpenBLAS (DYNAMIC_ARCH builds)
        "ATEN_CPU_CAPABILITY": "avx2",  # torch's own vectorised kernels
        "MKL_CBWR": "COMPATIBLE",  # torch's BLAS: one code branch on Intel and AMD alike
        "ONEDNN_MAX_CPU_ISA": "AVX2",  # torch's oneDNN
    }
    if "avx512f" in flags:  # NumPy refuses to disable a target the CPU does not have
        variables["NPY_DISABLE_CPU_FEATURES"] = _numpy_avx512_targets()
    return variables


_STATE: Numerics | None = None


def apply(environ: MutableMapping[str, str] | None = None) -> Numerics:
    """Set the portable profile's variables (those the caller has not set) unless
    ``SHARP_MJ_NUMERICS=native``; returns the profile of this process. Idempotent."""
    global _STATE
    if _STATE is not None and environ is None:
        return _STATE
    env = os.environ if environ is None else environ
    mode = env.get(MODE_VARIABLE, "portable").strip().lower() or "portable"
    model, flags = _cpu()
    wanted = portable_variables(flags) if platform.machine().lower() in ("x86_64", "amd64") else {}
    other = [f"{key}={env[key]}" for key, value in wanted.items() if env.get(key, value) != value]
    late = sorted(
        {READ_BY[key] for key, value in wanted.items() if env.get(key) != value} & set(sys.modules)
    )
    if mode not in MODES:
        reason = f"{MODE_VARIABLE}={mode!r} is not one of {', '.join(MODES)}: native kernels"
        mode = "native"
    elif mode == "native":
        reason = f"{MODE_VARIABLE}=native"
    elif not wanted:
        reason = "not an x86-64 CPU with AVX2 and FMA: each library's own kernels"
    else:
        for key, value in wanted.items():
            if READ_BY[key] not in late:
                env.setdefault(key, value)
        reason = "; ".join(
            [f"set by the caller: {', '.join(other)}"] * bool(other)
            + [f"{', '.join(late)} loaded before sharp_mj, with their own kernels"] * bool(late)
        )
    state = Numerics(
        mode=mode,
        applied=not reason,
        variables={key: env.get(key, "") for key in wanted},
        reason=reason,
        cpu=model,
    )
    if environ is None:
        _STATE = state
    return state


def current() -> Numerics:
    """The floating-point profile of this process (see :func:`apply`)."""
    return apply()


__all__ = ["MODES", "MODE_VARIABLE", "Numerics", "apply", "current", "portable_variables"]
