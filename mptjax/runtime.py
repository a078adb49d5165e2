"""Process-wide JAX settings. The command line turns them on; programs may call them too."""

import os

import jax

from mptjax.detect.weights import cache_dir
from mptjax.errors import UserError

# Programs that compile faster than this are not worth a disk round trip.
MIN_CACHED_COMPILE_S = 0.2


def use_compilation_cache() -> None:
    """Keep XLA's compiled programs in `<cache>/xla` (the user cache: `$MPTJAX_CACHE` or
    `~/.cache/mptjax`), so that a second run with the same shapes skips compiling (a YOLOX
    forward compiles for seconds). Cached programs are the ones a fresh compile gives:
    results do not change. With it on, the YOLOX forward's trace is kept beside them
    (``io.exported``)."""
    jax.config.update("jax_compilation_cache_dir", str(cache_dir() / "xla"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_CACHED_COMPILE_S)


def use_synchronous_cpu_dispatch() -> None:
    """Run jitted calls on the CPU in the calling thread.

    The tracker waits for every device call's costs right away, so asynchronous CPU dispatch
    buys nothing and costs a hand-over between threads per call (single-stream tracking is
    markedly faster without it; see docs/performance.md).
    """
    jax.config.update("jax_cpu_enable_async_dispatch", False)


def use_one_cpu_core() -> int | None:
    """Pin this process to one CPU core (the lowest it may use); returns it (None where the OS
    has no affinity call). Call it before JAX runs anything: XLA sizes and places its CPU
    thread pool when its client starts, and later threads inherit the pin.

    The tracker's jitted programs are tiny: spreading their kernels over cores costs more
    in cross-core wake-ups than it gains. Convolution nets (detectors, re-ID) do want every
    core, so this is for tracking-only processes.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return core


class AcceleratorError(UserError, RuntimeError):
    """The environment asks JAX for a platform this machine does not have (``JAX_PLATFORMS``)."""


def check_platforms() -> None:
    """Where ``JAX_PLATFORMS`` names the platforms to use, make sure JAX can start one of them
    now: a one-line ``AcceleratorError`` here, instead of an assertion deep in JAX later."""
    wanted = os.environ.get("JAX_PLATFORMS", "").strip()
    if not wanted:
        return
    try:
        jax.devices()
    except (RuntimeError, AssertionError) as err:     # JAX 0.10 asserts when no platform started
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise AcceleratorError(f"JAX_PLATFORMS={wanted}: JAX cannot start it on this machine ({reason}); "
                               "unset JAX_PLATFORMS to run on the CPU") from None
