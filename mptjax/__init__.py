"""mptjax: multi-person tracking in JAX.

The names a script needs, here (each imported on first use, so that ``import mptjax`` stays
light; the README's "As a library" uses them):

* ``config``: load, validate and dump configurations (``config.load()``, ``VIDEO_DEFAULTS``).
* ``Tracker`` and ``prefilter``: the host loop over batched streams, and the detections'
  score / size / NMS filter it expects first.
* ``runs``: what ``mptjax track`` runs (``runs.RunSpec``, ``runs.track_run``, ``runs.rerun``)
  and ``track_source`` for a live source.

The package is split the way the data flows, bottom to top (DESIGN.md maps every module):
``core`` (pure, jitted functions over padded ``[S, T, ...]`` arrays: boxes, the Kalman filter,
the cost terms, the step) and ``io`` (files, frames); ``assign`` and ``tracker`` (the thin host
loop, the frame written once for both loops, and the device-resident loop) and ``eval``
(MOTChallenge's scoring); ``detect`` and ``appearance`` (the detectors by name, re-ID);
``outputs`` (what a run writes), ``runs`` (the run layer), ``training`` (the networks'
training), ``view`` (the report page, the viewer) and ``cli``.
"""

import importlib

__version__ = "0.1.0"

# name -> (module, attribute or None for the module itself)
_EXPORTS = {
    "config": ("mptjax.config", None),
    "runs": ("mptjax.runs", None),
    "Tracker": ("mptjax.tracker", "Tracker"),
    "prefilter": ("mptjax.tracker.prefilter", "prefilter"),
    "track_source": ("mptjax.runs", "track_source"),
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'mptjax' has no attribute {name!r}")
    module, attribute = _EXPORTS[name]
    value = importlib.import_module(module)
    return value if attribute is None else getattr(value, attribute)


def __dir__():
    return sorted({*globals(), *_EXPORTS})
