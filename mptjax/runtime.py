"""Process-wide JAX settings that the command line turns on (programs may call them too)."""

import jax

from mptjax.detect.weights import cache_dir

# Programs that compile faster than this are not worth a disk round trip.
MIN_CACHED_COMPILE_S = 0.2


def use_compilation_cache():
    """Keep XLA's compiled programs in `<cache>/xla` (the user cache: `$MPTJAX_CACHE` or
    `~/.cache/mptjax`), so that a second run with the same shapes skips compiling: a YOLOX
    forward takes ~8 s to compile on the 2-core dev machine, ~4 s to load from there (the
    rest is tracing). The programs are the same as freshly compiled ones: results do not
    change."""
    jax.config.update("jax_compilation_cache_dir", str(cache_dir() / "xla"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_CACHED_COMPILE_S)
