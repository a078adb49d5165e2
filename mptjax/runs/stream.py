"""One stream tracked frame by frame, as its frames come: the online loop's body.

``StreamTracker.step`` takes one frame's detections (and its image, where camera motion or
appearance read it): the detections' filter (``prefilter``), the camera's motion since the
previous image, appearance where the config weighs it, one ``Tracker.step`` over the real gap,
and the rows final now with the frames in between filled (``rows.StepFiller``), as the offline
pipeline writes them. ``runs.online`` runs it over a live source; ``mptjax.supervision`` over
``sv.Detections`` a caller detected.
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from mptjax import rows as row_ops
from mptjax.config import Config, at_frame_rate
from mptjax.core.association import Switches
from mptjax.io.camera_motion import FrameMotion
from mptjax.tracker import Tracker
from mptjax.tracker.prefilter import prefilter


@dataclasses.dataclass
class LiveStats:
    """What a live run did: frames detected, the first and last of them, seconds per phase, and
    per frame with rows the lag: seconds from its arrival to its rows being final."""

    detected: int = 0
    first_frame: int | None = None
    last_frame: int | None = None
    seconds: dict = dataclasses.field(default_factory=lambda: dict.fromkeys(
        ("detect", "camera_motion", "appearance", "track"), 0.0))
    lags: list = dataclasses.field(default_factory=list)
    interrupted: bool = False
    motion: FrameMotion | None = None

    def add(self, phase: str, began: float) -> None:
        self.seconds[phase] += time.perf_counter() - began


def _appearance(cfg: Config) -> tuple[dict | None, bool]:
    """(re-ID variables or None, whether cues are computed) for the config, from the frames."""
    from mptjax.appearance import describe

    switches = Switches.of(cfg.association)
    if switches.reid and not cfg.appearance.reid_weights:
        warnings.warn("association.weight_appearance > 0 with appearance.reid_weights empty asks for "
                      "features from detection files, which a live source has not: tracking without "
                      "re-ID features", stacklevel=4)
    reid = switches.reid and bool(cfg.appearance.reid_weights)
    return (describe.reid_variables(cfg.appearance.reid_weights) if reid else None), bool(switches.cues)


class StreamTracker:
    """One stream's tracker, fed a frame at a time (frame numbers increasing, any gaps).

    cfg: the config (life times taken at ``frame_rate`` frames a second, ``config.at_frame_rate``;
    None: not known, the counts are frames); stats: filled as it goes (``LiveStats``).
    """

    def __init__(self, cfg: Config, frame_rate: float | None = None, stats: LiveStats | None = None):
        from mptjax.core.cues import CUE_DIM

        self.stats = LiveStats() if stats is None else stats
        self.cfg = at_frame_rate(cfg, frame_rate or 0.0)
        self.variables, self.with_cues = _appearance(self.cfg)
        feature_dim, cue_dim = (128 if self.variables is not None else 0), (CUE_DIM if self.with_cues else 0)
        self.described = feature_dim + cue_dim > 0
        self.tracker = Tracker.from_config(self.cfg, 1, feature_dim=feature_dim, cue_dim=cue_dim)
        estimating = self.cfg.camera_motion.source in ("auto", "frames")
        self.stats.motion = FrameMotion(self.cfg.camera_motion) if estimating else None
        self.filler = row_ops.StepFiller()
        self.kept = np.zeros(0, np.int64)   # the last step's detections that passed the filter

    def step(self, number: int, tlwh: np.ndarray, scores: np.ndarray, image: np.ndarray | None = None) -> np.ndarray:
        """Frame ``number``'s detections tlwh [N, 4] px and scores [N] (and its BGR image [H, W, 3],
        or None: a static camera assumed, no appearance) -> rows [K, 7] final now, of this frame
        and earlier ones. ``kept`` then holds the indices [N'] of the detections that passed the
        filter, in the order the tracker took them (``Tracker.detection_ids``)."""
        stats = self.stats
        if stats.last_frame is not None and number <= stats.last_frame:
            raise ValueError(f"frame {number} comes after frame {stats.last_frame}: frames must be increasing")
        dets, self.kept = prefilter(np.c_[np.asarray(tlwh, float).reshape(-1, 4), np.asarray(scores, float)],
                                    self.cfg.detections)
        began = time.perf_counter()
        warp = None
        if stats.motion is not None and image is not None:    # the motion since the last image seen
            warp = stats.motion.add(stats.motion.shrink(image), dets[:, :4])
        stats.add("camera_motion", began)
        began = time.perf_counter()
        features = None
        if self.described:
            if image is None:
                raise ValueError("the config weighs appearance (re-ID or hand-made cues), which needs "
                                 "each frame's image: pass it")
            from mptjax.appearance.describe import describe_frame

            features = [describe_frame(image, dets[:, :4], self.variables, self.with_cues)]
        stats.add("appearance", began)
        gap = 1 if stats.last_frame is None else number - stats.last_frame
        stats.first_frame = number if stats.first_frame is None else stats.first_frame
        began = time.perf_counter()
        out = self.tracker.step([dets], features, frames=np.array([gap]),
                                warps=None if warp is None else warp[None])[0]
        stats.add("track", began)
        stats.detected, stats.last_frame = stats.detected + 1, number
        self.filler.add(number)
        return self._final(out)

    def finish(self, last_frame: int | None = None) -> np.ndarray:
        """The rows held back at the end: the last frame's and, with ``last_frame`` (the last
        frame the source had), the Kalman predictions up to it."""
        if self.stats.last_frame is None:
            return row_ops.empty()
        after = None if last_frame is None else np.array([max(last_frame - self.stats.last_frame, 0)])
        began = time.perf_counter()
        out = self.tracker.finish(after)[0]
        self.stats.add("track", began)
        return self._final(out)

    def _final(self, out: np.ndarray) -> np.ndarray:
        return self.filler.fill(row_ops.to_frames(out, self.stats.first_frame))
