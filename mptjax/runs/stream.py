"""Streams tracked frame by frame, as their frames come: the online loop's body.

``StreamTracker.step`` takes each stream's new frame's detections (and its image, where camera
motion or appearance read it), or nothing for a stream without one: per stream the detections'
filter (``prefilter``), the camera's motion since its previous image and appearance where the
config weighs it; then one batched ``Tracker.step`` over each stream's real gap, and each
stream's rows final now with the frames in between filled (``rows.StepFiller``), as the offline
pipeline writes them. ``runs.online`` runs it over live sources (one, or many cameras in one
process); ``mptjax.supervision`` over ``sv.Detections`` a caller detected.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Sequence
from typing import NamedTuple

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


class Frame(NamedTuple):
    """One stream's new frame: its number, its detections tlwh [N, 4] px and scores [N], and its
    BGR image [H, W, 3] (None: a static camera assumed, no appearance)."""

    number: int
    tlwh: np.ndarray
    scores: np.ndarray
    image: np.ndarray | None = None


class StreamTracker:
    """S streams' tracker, fed their frames as they come (each stream's frame numbers
    increasing, any gaps; a stream without a new frame sits the step out), one batched
    ``Tracker.step`` for all of them.

    cfg: the config, its life times taken at each stream's ``frame_rates`` frames a second
    (``config.at_frame_rate``; None: not known, the counts are frames); stats: each stream's,
    filled as it goes (``LiveStats``; the batched step's seconds shared among the streams in it).
    """

    def __init__(self, cfg: Config, frame_rates: Sequence[float | None] = (None,),
                 stats: Sequence[LiveStats] | None = None):
        from mptjax.core.cues import CUE_DIM

        self.stats = [LiveStats() for _ in frame_rates] if stats is None else list(stats)
        cfgs = [at_frame_rate(cfg, rate or 0.0) for rate in frame_rates]
        self.cfg = cfgs[0]
        self.variables, self.with_cues = _appearance(self.cfg)
        feature_dim, cue_dim = (128 if self.variables is not None else 0), (CUE_DIM if self.with_cues else 0)
        self.width = feature_dim + cue_dim          # each detection's features row: re-ID, then cues
        self.tracker = Tracker.from_config(self.cfg, len(cfgs), stream_configs=cfgs, feature_dim=feature_dim,
                                           cue_dim=cue_dim)
        self.estimating = self.cfg.camera_motion.source in ("auto", "frames")
        for stats in self.stats:
            stats.motion = FrameMotion(self.cfg.camera_motion) if self.estimating else None
        self.fillers = [row_ops.StepFiller() for _ in cfgs]
        self.kept = [np.zeros(0, np.int64) for _ in cfgs]   # each stream's last detections that passed the filter

    def step(self, frames: Sequence[Frame | None]) -> list[np.ndarray]:
        """Each stream's new ``Frame``, or None -> each stream's rows [K, 7] final now, of its
        frames up to this one. ``kept[s]`` then holds the indices [N'] of stream s's detections
        that passed the filter, in the order the tracker took them (``Tracker.detection_ids``)."""
        streams = len(self.stats)
        dets = [np.zeros((0, 5))] * streams                   # a stream sitting the step out: nothing
        features = [np.zeros((0, self.width), np.float32)] * streams
        gaps, warps = np.ones(streams, np.int64), np.tile(np.eye(2, 3), (streams, 1, 1))
        for s, frame in enumerate(frames):
            if frame is not None:
                dets[s], features[s], gaps[s], warp = self._inputs(s, frame)
                if warp is not None:
                    warps[s] = warp
        active = np.array([frame is not None for frame in frames])
        began = time.perf_counter()
        out = self.tracker.step(dets, features if self.width else None, active=None if active.all() else active,
                                frames=gaps, warps=warps if self.estimating else None)
        share = (time.perf_counter() - began) / max(int(active.sum()), 1)
        for s, frame in enumerate(frames):
            if frame is not None:
                stats = self.stats[s]
                stats.seconds["track"] += share
                stats.detected, stats.last_frame = stats.detected + 1, frame.number
                self.fillers[s].add(frame.number)
        return [self._final(s, rows) for s, rows in enumerate(out)]

    def _inputs(self, s: int, frame: Frame):
        """Stream s's frame -> (detections [N', 5] that pass the filter, their features, the
        frames since its previous step, the camera's map since its previous image or None)."""
        stats = self.stats[s]
        if stats.last_frame is not None and frame.number <= stats.last_frame:
            raise ValueError(f"frame {frame.number} comes after frame {stats.last_frame}: frames must be increasing")
        dets, self.kept[s] = prefilter(np.c_[np.asarray(frame.tlwh, float).reshape(-1, 4),
                                             np.asarray(frame.scores, float)], self.cfg.detections)
        began = time.perf_counter()
        warp = None
        if stats.motion is not None and frame.image is not None:    # the motion since the last image seen
            warp = stats.motion.add(stats.motion.shrink(frame.image), dets[:, :4])
        stats.add("camera_motion", began)
        began = time.perf_counter()
        features = np.zeros((len(dets), self.width), np.float32)
        if self.width:
            if frame.image is None:
                raise ValueError("the config weighs appearance (re-ID or hand-made cues), which needs "
                                 "each frame's image: pass it")
            from mptjax.appearance.describe import describe_frame

            features = describe_frame(frame.image, dets[:, :4], self.variables, self.with_cues)
        stats.add("appearance", began)
        stats.first_frame = frame.number if stats.first_frame is None else stats.first_frame
        return dets, features, 1 if stats.last_frame is None else frame.number - stats.last_frame, warp

    def finish(self, last_frames: Sequence[int | None] | None = None) -> list[np.ndarray]:
        """Each stream's rows held back at the end: its last frame's and, with its entry of
        ``last_frames`` (the last frame its source had), the Kalman predictions up to it."""
        last_frames = [None] * len(self.stats) if last_frames is None else last_frames
        after = np.array([0 if last is None or st.last_frame is None else max(last - st.last_frame, 0)
                          for st, last in zip(self.stats, last_frames)])
        began = time.perf_counter()
        out = self.tracker.finish(after if any(last is not None for last in last_frames) else None)
        share = (time.perf_counter() - began) / len(self.stats)
        for stats in self.stats:
            stats.seconds["track"] += share
        return [self._final(s, rows) if self.stats[s].last_frame is not None else row_ops.empty()
                for s, rows in enumerate(out)]

    def _final(self, s: int, out: np.ndarray) -> np.ndarray:
        return self.fillers[s].fill(row_ops.to_frames(out, self.stats[s].first_frame or 1))
