"""mptjax: multi-person tracking in JAX.

The package is split the way the data flows:

* ``mptjax.core``: pure, jitted functions over padded ``[S, T, ...]`` arrays (boxes, Kalman
  filter, gated costs). No Python object per track.
* ``mptjax.assign`` and ``mptjax.tracker``: the thin host loop (Hungarian assignment, track
  life cycle, IDs).
* ``mptjax.io``, ``mptjax.eval``, ``mptjax.config``, ``mptjax.cli``: files, scoring,
  configuration and the command line.
"""

__version__ = "0.1.0"
