"""A detector's traced program kept across processes (``jax.export``), beside XLA's compiled ones.

Tracing the Flax YOLOX-Nano to a program takes about a second on a 2-core CPU (its ~100
convolution modules), every process, before XLA's persistent cache can hand back the compiled
program. Where that cache is on (``runtime.use_compilation_cache``, as the CLI runs), the
traced program is serialised next to it, under ``<cache>/exported/``, and a later process
deserialises it instead of tracing. The file's name is a hash of everything the trace depends
on: the JAX and jaxlib versions and the flags tracing reads (64-bit types, matmul precision), the
source of the whole ``mptjax`` package (the network, its decoding, NMS and what they import), the
static arguments and the inputs' shapes and dtypes; so a changed input, setting or line of code
is another file, never a stale program. The weights are inputs of the program, not part of it.
A file that does not read back is traced again and replaced.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable
from functools import cache
from pathlib import Path

import jax
import jaxlib
from jax import export

from mptjax.io.atomic import write_bytes

SOURCE = Path(__file__).parents[1]     # the package: a detector's trace runs code from several of its parts


@cache
def _source_digest() -> str:
    digest = hashlib.sha256()
    for path in sorted(SOURCE.rglob("*.py")):
        digest.update(str(path.relative_to(SOURCE)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def folder() -> Path | None:
    """Where traced programs are kept: beside XLA's persistent cache, or None where it is off."""
    compiled = jax.config.jax_compilation_cache_dir
    return Path(compiled).parent / "exported" if compiled else None


def key(static, args) -> str:
    """The file name of a trace of a function with ``static`` settings (a repr-able value)
    over ``args`` (a pytree of arrays or ``jax.ShapeDtypeStruct``)."""
    avals = [(tuple(a.shape), str(a.dtype)) for a in jax.tree.leaves(args)]
    flags = (jax.config.jax_enable_x64, jax.config.jax_default_matmul_precision)   # what tracing reads
    parts = (jax.__version__, jaxlib.__version__, jax.default_backend(), _source_digest(), repr(flags),
             repr(static), str(jax.tree.structure(args)), repr(avals))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:32] + ".jaxexport"


def ahead_of_time(fn: Callable, static, args) -> Callable:
    """``jax.jit(fn)`` for calls shaped like ``args``, its trace kept in ``folder()`` (read from
    there when an earlier process kept it); where no cache is on, ``fn`` itself (it calls jitted
    code, whose compiled programs its callers then share: a detector made again compiles nothing).
    ``static``: what besides the inputs' shapes fixes the trace (fn's closed-over settings)."""
    where = folder()
    if where is None:
        return fn
    path = where / key(static, args)
    if path.exists():
        try:
            return jax.jit(export.deserialize(bytearray(path.read_bytes())).call)
        except Exception as err:   # a truncated or foreign file: trace again, replace it
            warnings.warn(f"{path}: not a traced program ({type(err).__name__}); tracing again", stacklevel=2)
    traced = export.export(jax.jit(fn), platforms=(jax.default_backend(),))(*args)
    try:
        write_bytes(path, traced.serialize())
    except OSError as err:        # a read-only cache costs the next process a trace, nothing else
        warnings.warn(f"{path}: traced program not kept ({err})", stacklevel=2)
    return jax.jit(traced.call)
