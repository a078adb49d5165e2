"""The detector's input scale chosen for the scene: ``--input-scale auto``.

A wide shot's far people are 20-40 px tall, and YOLOX-Nano at the frame's own size misses many
of them (AP50 0.85 on 3x3 mosaics of PETS09-S2L1 frames, people 18-39 px; 0.90 at 1.5x:
docs/results.md, "Small people"). ``SceneScale`` detects a scene's first batch at the frame's
own size, takes the median height of the people it found there with a score of 0.5 or more,
and keeps for the rest of the scene the scale that brings that height to ``TARGET_HEIGHT``
(``scale_for``): a scene whose people are already that tall runs exactly as at scale 1, and a
scene compiles at most two input sizes. The first batch is of consecutive frames whatever the
detection schedule: a scene detected every n-th frame is given its first frames to ``choose``
from (``runs.detection.detect_frames``), so that it gets the scale that detecting every frame
gets, not one of frames spread over n times as long.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mptjax.detect.detector import Detector, FrameDetections

TARGET_HEIGHT = 48.0     # px: the height YOLOX-Nano finds people at (recall 0.88 at 1.5x mosaics)
MAX_SCALE = 2.0          # 2.0 found no more than 1.5 on the mosaics, at 1.6x its time
MAX_SIDE = 1920          # px: the long side of the scaled input (a 1080p frame stays at 1x)
CONFIDENT = 0.5          # the score of the detections whose heights count
FEWEST = 3               # fewer confident people than this: the scene stays at 1x
STEP = 0.25              # scales in quarter steps, so that few input sizes are compiled


def scale_for(heights: Sequence[float], frame_shape: tuple[int, ...]) -> float:
    """The input scale for a scene whose first frames' confident people are ``heights`` px tall,
    in frames of ``frame_shape`` (H, W, ...): TARGET_HEIGHT / their median, in STEP steps
    (rounded down), between 1 and MAX_SCALE, the scaled long side at most MAX_SIDE."""
    if len(heights) < FEWEST:
        return 1.0
    wanted = TARGET_HEIGHT / float(np.median(heights))
    largest = min(MAX_SCALE, MAX_SIDE / max(frame_shape[:2]))
    return max(1.0, math.floor(min(wanted, largest) / STEP) * STEP)


class SceneScale:
    """A detector whose input scale is chosen from the scene's first batch (``scale_for``), or
    from the frames given to ``choose`` before it; ``inner`` is YOLOX (tiled or not), anything
    with ``with_input_scale``. ``chosen`` is None until then. One instance per scene:
    ``for_scene()`` gives a new one."""

    def __init__(self, inner: Detector):
        self.inner, self.detector, self.chosen = inner, inner, None
        self.name, self.classes = f"{inner.name}+scene-scale", inner.classes

    def for_scene(self) -> SceneScale:
        return SceneScale(self.inner)

    def choose(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        """Choose the scene's scale from ``images`` (its first frames) and return their detections
        at 1x, by which it chose."""
        found = self.inner(images, bgr)
        confident = found.valid & (found.scores >= CONFIDENT)
        heights = (found.boxes[..., 3] - found.boxes[..., 1])[confident]
        self.chosen = scale_for(heights, np.shape(images[0]))
        if self.chosen != 1.0:
            self.detector = self.inner.with_input_scale(self.chosen)
        return found

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        if self.chosen is not None:
            return self.detector(images, bgr)
        found = self.choose(images, bgr)
        return found if self.chosen == 1.0 else self.detector(images, bgr)


def chosen_scale(detector: Detector) -> float | None:
    """The scale a ``SceneScale`` chose for its scene; None for any other detector (or before)."""
    return detector.chosen if isinstance(detector, SceneScale) else None
