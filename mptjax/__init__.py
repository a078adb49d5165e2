"""mptjax: multi-person tracking in JAX.

The package is split the way the data flows (DESIGN.md maps every module):

* ``mptjax.core``: pure, jitted functions over padded ``[S, T, ...]`` arrays: boxes, the Kalman
  filter, the cost terms (``core.terms``) and the step. No Python object per track.
* ``mptjax.assign`` and ``mptjax.tracker``: the thin host loop (Hungarian assignment, the frame
  written once for both loops, life cycle, IDs, output rows) and the device-resident loop.
* ``mptjax.detect`` and ``mptjax.appearance``: the detectors (a registry by name) and re-ID.
* ``mptjax.runs``: the run layer (a batch of sequences tracked, groups of them, run
  directories and their records, grid searches, the online loop for live sources);
  ``mptjax.outputs``: what a run writes (result files, exports, the annotated video, a followed
  person); ``mptjax.view``: what reads run directories back (the report page, the viewer).
* ``mptjax.io``, ``mptjax.eval``, ``mptjax.config``, ``mptjax.cli``: files, scoring,
  configuration and the command line.
"""

__version__ = "0.1.0"
