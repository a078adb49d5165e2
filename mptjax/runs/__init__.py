"""The run layer: a batch of sequences tracked (``batch``), groups of them as units of work,
here or on Ray (``groups``), a run directory written and rerun (``directory``), its record
(``record``), grids of settings (``sweep``) and the online loop for live sources (``online``).

The names a script needs to run what ``mptjax track`` runs are here: ``RunSpec``,
``DetectorSpec``, ``track_run``, ``rerun`` and ``Rerun``.
"""

from mptjax.runs.directory import DetectorSpec, Rerun, RunSpec, rerun, track_run

__all__ = ["DetectorSpec", "Rerun", "RunSpec", "rerun", "track_run"]
