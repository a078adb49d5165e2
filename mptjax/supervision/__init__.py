"""supervision in and out: mptjax where ``sv.Detections`` already flow.

``Tracker`` has the shape of roboflow ``trackers``' trackers (``update(detections, frame=None)
-> sv.Detections`` with ``tracker_id``, ``reset()``), so that a script written for them swaps
one line; ``to_detections`` and ``from_detections`` convert between ``sv.Detections`` and
mptjax's arrays. Needs the optional extra: ``pip install mptjax[supervision]``.
"""

from mptjax.supervision.convert import from_detections, to_detections
from mptjax.supervision.tracker import Tracker

__all__ = ["Tracker", "from_detections", "to_detections"]
