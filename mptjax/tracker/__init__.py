"""The tracker: a fixed program (``program.TrackerProgram``) and the two loops that run it,
the host loop (``host.Tracker``: one jitted device call per frame around scipy's assignment)
and the device-resident loop (``resident.run``: whole chunks of frames in one ``lax.scan``).
Both run the same frame (``frame.track_frame``); the host loop is the reference.
"""

from mptjax.tracker.host import Tracker
from mptjax.tracker.params import TrackerParams
from mptjax.tracker.program import TrackerProgram

__all__ = ["Tracker", "TrackerParams", "TrackerProgram"]
