"""The config's ``tracker`` section: the track life cycle and what is written."""

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class TrackerParams:
    """Track life cycle and output."""

    max_age: int = 30             # frames a confirmed track survives without a match
    n_init: int = 3               # consecutive hits to confirm a track
    matching: Literal["cascade", "global"] = "cascade"  # by frames since update, or one Hungarian
    budget: int = 100             # appearance features kept per track
    output_boxes: Literal["detection", "filtered"] = "filtered"  # Kalman-updated or raw box
    emit_tentative: bool = True   # on confirmation, also write the track's tentative frames
    fill_gaps: int = 8            # on re-detection after <= this many missed frames, also
                                  # write linearly interpolated boxes for the missed frames
    # Detecting every n-th frame, the frames in between: "interpolate" (linear between a
    # track's corrected boxes, written once its next detection matches) or "predict" (the
    # Kalman prediction from its last detection, which uses no later frame).
    between_detections: Literal["interpolate", "predict"] = "interpolate"
