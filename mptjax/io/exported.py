"""Traced programs kept across processes (``jax.export``), beside XLA's compiled ones.

Tracing a jitted function to a program happens in every process, before XLA's persistent cache
can hand back the compiled program: about a second for the Flax YOLOX-Nano (its ~100
convolution modules), 0.3-0.5 s for the tracker's two device halves over a run's few shapes.
Where that cache is on (``runtime.use_compilation_cache``, as the CLI runs), ``kept`` serialises
each trace next to it, under ``<cache>/exported/``, and a later process deserialises it instead of
tracing. The file's name is a hash of everything the trace depends on: the JAX and jaxlib
versions and the flags tracing reads (64-bit types, matmul precision), the source of the whole
``mptjax`` package (the function and all it calls), the static settings, the inputs' structure,
shapes and dtypes; so a changed input, setting or line of code is another file, never a stale
program. Weights and numbers are inputs of the program, not part of it. A file that does not
read back is traced again and replaced.

A kept program takes and returns its pytrees flat; the file also holds the outputs' structure,
pickled (the structures of our own dataclasses and named tuples, which ``jax.export`` does not
serialise).
"""

from __future__ import annotations

import hashlib
import pickle
import warnings
from collections.abc import Callable
from functools import cache
from pathlib import Path

import jax
import jaxlib
from jax import export

from mptjax.io.atomic import write_bytes

SOURCE = Path(__file__).parents[1]     # the package: a trace runs code from several of its parts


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


def kept(fn: Callable, static) -> Callable:
    """``fn`` (jitted, or calling jitted code) with its trace for each structure and shapes of its
    arguments kept in ``folder()``, read from there when an earlier process kept it; where no cache
    is on, ``fn`` itself. ``static``: what besides the arguments fixes the trace (the settings fn
    closes over), a repr-able value.

    With the cache on, calls go through one ``jax.jit`` (its C++ dispatch: no cost a call over
    ``fn``'s) whose trace, once a process for each structure and shapes, is the kept program's
    (read or traced and kept; ``_read_or_trace``): a few milliseconds where tracing ``fn`` takes
    tens to hundreds. Programs traced while one cache folder was on stay this process's after
    another is set."""

    def from_kept(args, kwargs):          # traced by jax.jit, once a structure and shapes
        leaves, tree = jax.tree.flatten((args, kwargs))
        avals = [jax.ShapeDtypeStruct(x.shape, x.dtype) for x in leaves]
        program, out_tree = _read_or_trace(fn, folder() / key((static, str(tree)), avals), tree, avals)
        return jax.tree.unflatten(out_tree, program.call(*leaves))

    dispatch = jax.jit(from_kept)

    def call(*args, **kwargs):
        if not jax.config.jax_compilation_cache_dir:     # folder()'s test, without building its path a call
            return fn(*args, **kwargs)
        return dispatch(args, kwargs)

    return call


def _read_or_trace(fn, path: Path, tree, avals) -> tuple[export.Exported, object]:
    """(the program over the flat leaves, the outputs' structure): read from path, or traced
    from fn over leaves of these avals (structure tree) and written there."""
    if path.exists():
        try:
            serialised, out_tree = pickle.loads(path.read_bytes())
            return export.deserialize(bytearray(serialised)), out_tree
        except Exception as err:   # a truncated or foreign file: trace again, replace it
            warnings.warn(f"{path}: not a traced program ({type(err).__name__}); tracing again", stacklevel=3)
    out_trees = []

    def flat(*flat_leaves):
        args, kwargs = jax.tree.unflatten(tree, flat_leaves)
        out, out_tree = jax.tree.flatten(fn(*args, **kwargs))
        out_trees.append(out_tree)
        return out

    traced = export.export(jax.jit(flat), platforms=(jax.default_backend(),))(*avals)
    try:
        write_bytes(path, pickle.dumps((traced.serialize(), out_trees[0])))
    except OSError as err:        # a read-only cache costs the next process a trace, nothing else
        warnings.warn(f"{path}: traced program not kept ({err})", stacklevel=3)
    return traced, out_trees[0]
