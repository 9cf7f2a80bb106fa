"""Pins that make the CPU evaluation the same bits on every x86-64 host with AVX2 and FMA (docs/model.md §10.7).

``import vs_paper`` calls :func:`apply`, so ``make paper``, ``make lab``, the tests and the scripts run
pinned, and so do the worker processes they spawn (they inherit the environment). A pin is an
environment variable read when its library starts: XLA's flags when jax compiles its first program
(after ``import jax`` is fine), numpy's when numpy is first imported (a process that imported numpy
before ``vs_paper`` keeps numpy's own choice; notebooks 02-06 import vs_paper first).
``VS_PAPER_HOST_PINS=0`` turns every pin off, to measure what they change. The XLA flags are set only where
JAX runs on the CPU (``JAX_PLATFORMS=cpu``, which ``make paper`` on a CPU and the tests set).

What each one pins (measured on the 2-core AMD EPYC VM, AVX2 and FMA without AVX-512; §10.7):

* ``--xla_cpu_max_isa=AVX2``: XLA:CPU compiles for the host's instruction set, so an AVX-512 host would
  get other code. Capped at AVX2, it gets the AVX2 feature set this VM has (a no-op here).
* ``--xla_cpu_enable_platform_dependent_math=false``: XLA:CPU runs the dots (the policy MLP) in YNNPACK,
  which picks a kernel at run time from the host's instruction sets and a cost model. With XLA's
  default any kernel may be picked, e.g. one summing k in pairs or fours, and which one follows the
  host. Off, XLA asks YNNPACK for consistent arithmetic (``YNN_FLAG_CONSISTENT_ARITHMETIC``): for float
  dots only kernels that sum k one at a time, in order, with FMA, the same bits on every host this build
  runs on. It changes this VM's bits at a batch of 1000 (the push chunks), not at 24 (tracking) or 1.
* ``NPY_ENABLE_CPU_FEATURES=X86_V3``: numpy dispatches its own SIMD loops by the host's features, and
  on an AVX-512 host takes SVML's float64 sin, cos, exp, ... (other last bits than glibc's): capped at
  x86-64-v3, as on this VM (a no-op here). Set only on an x86-64-v3 host (AVX2, FMA, BMI1/2, F16C,
  LZCNT, MOVBE) with numpy 2.4 or later: numpy refuses a feature the CPU lacks (and such a host computes
  other bits anyway) or a name it does not know.

Not pinned, because nothing follows them (§10.7): the number of cores (XLA's and YNNPACK's threads
split rows, not sums; ``mujoco.batch`` is bitwise at any thread count and runs one thread here), and
OpenBLAS's core type (the C engine does not call it; the push boundary's fit gave the same bits with
every core type tried). Left to the host, because no flag reaches them: libm (glibc picks its FMA
variants of sin, exp, pow, ... on every AVX2+FMA host; another glibc version may round otherwise) and
onnxruntime's kernels (sim2sim).
"""
from __future__ import annotations

import os
import platform
import shlex

#: XLA flags (name -> value) every process gets, replacing the same flags given in ``XLA_FLAGS``
XLA_PINS = {"xla_cpu_max_isa": "AVX2", "xla_cpu_enable_platform_dependent_math": "false"}
#: environment variables set on an x86-64-v3 host (see the module doc)
V3_PINS = {"NPY_ENABLE_CPU_FEATURES": "X86_V3"}
#: ``VS_PAPER_HOST_PINS=0``: no pins
SWITCH = "VS_PAPER_HOST_PINS"
#: /proc/cpuinfo flags of x86-64-v3 (``abm`` is Linux's name for LZCNT)
_V3_FLAGS = {"avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "abm", "movbe"}


def is_x86_64_v3(cpuinfo: str | None = None) -> bool:
    """Whether this is a Linux x86-64 host with every x86-64-v3 feature (``cpuinfo``: the text of
    /proc/cpuinfo, read if None)."""
    if cpuinfo is None:
        if platform.machine().lower() not in ("x86_64", "amd64"):
            return False
        try:
            with open("/proc/cpuinfo") as f:
                cpuinfo = f.read()
        except OSError:
            return False
    for line in cpuinfo.splitlines():
        if line.startswith("flags"):
            return _V3_FLAGS <= set(line.partition(":")[2].split())
    return False


def xla_flags(current: str = "", pins: dict | None = None) -> str:
    """``current`` (an ``XLA_FLAGS`` value) with the pinned flags set to their pinned values: any earlier
    setting of a pinned flag is dropped, the other flags are kept in order."""
    pins = XLA_PINS if pins is None else pins
    kept = [f for f in shlex.split(current) if f.lstrip("-").partition("=")[0] not in pins]
    return " ".join(kept + [f"--{k}={v}" for k, v in pins.items()])


def _numpy_knows_x86_v3() -> bool:
    """Whether the installed numpy names its dispatch targets X86_V2/V3/V4 (numpy 2.4, the lock's: an
    older one refuses ``X86_V3`` at import), read without importing numpy (that would be too late)."""
    from importlib import metadata

    try:
        major, minor = (int(x) for x in metadata.version("numpy").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return False
    return (major, minor) >= (2, 4)


def pinned_environment(environ=None, cpuinfo: str | None = None) -> dict:
    """The variables :func:`apply` sets in ``environ`` (default ``os.environ``); empty when
    ``VS_PAPER_HOST_PINS=0``."""
    environ = os.environ if environ is None else environ
    if environ.get(SWITCH, "").strip() == "0":
        return {}
    out = {}
    # XLA's flags only where JAX runs on the CPU (JAX_PLATFORMS=cpu, as make paper and the tests set it): they
    # pin nothing on a GPU, and a jaxlib that does not know a flag aborts (a GPU machine's may be another)
    if environ.get("JAX_PLATFORMS", "").strip().lower() == "cpu":
        out["XLA_FLAGS"] = xla_flags(environ.get("XLA_FLAGS", ""))
    if is_x86_64_v3(cpuinfo) and _numpy_knows_x86_v3():
        out.update(V3_PINS)
    return out


def apply(environ=None) -> dict:
    """Set the pins in ``environ`` (default ``os.environ``); returns what was set."""
    environ = os.environ if environ is None else environ
    pins = pinned_environment(environ)
    environ.update(pins)
    return pins
