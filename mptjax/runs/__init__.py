"""The run layer: a batch of sequences tracked (``batch``), groups of them as units of work,
here or on Ray (``groups``), a run directory written and rerun (``directory``), its record
(``record``), grids of settings (``sweep``) and the online loop for live sources (``online``).

The names a script needs to run what ``mptjax track`` runs are here: ``RunSpec``,
``DetectorSpec``, ``track_run``, ``rerun`` and ``Rerun``, and ``track_source`` for a live source.
"""

from mptjax.runs.directory import DetectorSpec, Rerun, RunSpec, rerun, track_run
from mptjax.runs.online import track_source

__all__ = ["DetectorSpec", "Rerun", "RunSpec", "rerun", "track_run", "track_source"]
