"""The config's ``tracker`` section: the track life cycle and what is written."""

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class TrackerParams:
    """Track life cycle and output."""

    max_age: int = 90             # frames (at reference_fps) a confirmed track survives unmatched
    n_init: int = 3               # consecutive hits to confirm a track
    matching: Literal["cascade", "global"] = "global"  # one Hungarian, or by frames since update
    budget: int = 100             # appearance features kept per track
    output_boxes: Literal["detection", "filtered"] = "filtered"  # Kalman-updated or raw box
    emit_tentative: bool = True   # on confirmation, also write the track's tentative frames
    fill_gaps: int = 30           # on re-detection after <= this many missed frames, also
                                  # write linearly interpolated boxes for the missed frames
    # Detecting every n-th frame, the frames in between: "interpolate" (linear between a
    # track's corrected boxes, written once its next detection matches) or "predict" (the
    # Kalman prediction from its last detection, which uses no later frame).
    between_detections: Literal["interpolate", "predict"] = "interpolate"
    # Where a run's frames are stepped: "host" (one device call a frame around the host's
    # matching with scipy: the reference) or "device" (whole chunks of frames in one jitted
    # loop, ``tracker.resident``; detections known in advance, same results where the
    # assignments' optima are unique).
    loop: Literal["host", "device"] = "host"
    # The frame rate that ``max_age``, ``fill_gaps`` and ``linking.max_gap`` are counted at: a
    # sequence at f frames a second gets them scaled by f / reference_fps (``config.at_frame_rate``),
    # so that they are durations (30: max_age 90 is 3 s, 21 frames at PETS09's 7 fps; ByteTrack
    # scales its buffer by frame rate / 30 alike). 0: they count the sequence's own frames.
    reference_fps: float = 30.0


# The life-cycle limits that may differ between the streams of one batch (``lifecycle.Limits`` and
# ``output.RowWriter`` keep them as [S] arrays); every other setting changes what the batch
# computes, so it is shared.
PER_STREAM = ("max_age", "n_init", "fill_gaps")


def without_limits(params: TrackerParams) -> TrackerParams:
    """params with the ``PER_STREAM`` fields zeroed: what the streams of one batch must share."""
    return dataclasses.replace(params, **dict.fromkeys(PER_STREAM, 0))


def shared(params: Sequence[TrackerParams]) -> TrackerParams:
    """The settings the streams share (``without_limits``: the limits live per stream in
    ``lifecycle.Limits`` and ``output.RowWriter``); ValueError when the streams' params differ in
    any other field."""
    settings = {without_limits(p) for p in params}
    if len(settings) != 1:
        raise ValueError(f"the streams of one batch may differ only in {', '.join(PER_STREAM)}; "
                         f"these tracker settings differ: {sorted(_differing(params))}")
    return settings.pop()


def _differing(params):
    fields = [f.name for f in dataclasses.fields(TrackerParams) if f.name not in PER_STREAM]
    return [name for name in fields if len({getattr(p, name) for p in params}) > 1]
