"""Camera motion: the 2x3 map from each frame's pixels to the next one's, from the frames
themselves or from a sequence's ``gmc.txt``, for the tracker to move its tracks by.

A moving camera moves every person in the image; a filter that does not know it predicts
them where they were. ``FrameMotion`` estimates the map as BoT-SORT's GMC does: corners on a
downscaled grey frame, away from the detected people and the image border, followed into the
next frame by pyramidal Lucas-Kanade flow, and a similarity (rotation, uniform scale, shift)
fitted with RANSAC. A similarity, not a full affine map: pans, tilts, zooms and roll are
similarities, and the two extra degrees of freedom (shear, unequal scales) would mostly fit
the noise of features crowded on one side of the frame, distorting every box's aspect ratio.
A frame without enough texture gets the identity, and is counted.

With ``still_frames`` > 0 (10 by default; docs/performance.md says what it saves and how it was chosen), a
camera found still (``still_frames`` estimates in a row that move no point of the frame by
``still_px`` or more) is then checked every ``still_check``-th frame only, against the last
frame estimated: the frames between get the identity, exact for a still camera, and the first
motion found ends it (its map spans the frames since that last estimate, which the tracker
composes as it composes the frames between detections). Decided from the estimates in frame
order alone, so the same frames give the same maps.

``CameraMotion`` holds a sequence's maps, one per frame ([L, 2, 3]: row f - 1 maps frame
f - 1 to frame f; row 0 is the identity); ``between`` composes them over the frames a
tracker step spans (detecting every n-th frame).
"""

import time
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

IDENTITY = np.eye(2, 3)
# Lucas-Kanade's window, px at the downscaled width. 15 rather than OpenCV's 21: on the panned
# PETS clip as exact (mean error 0.05 px) at two thirds of the time; with 150 corners instead of
# 300, the estimate costs ~2/3 as much (docs/performance.md, "Camera motion from frames").
LK_WINDOW = (15, 15)


@dataclass(frozen=True)
class CameraMotionParams:
    """The config's ``camera_motion`` section."""

    # auto: a sequence folder's gmc.txt where it has one, else estimated from the frames of videos
    # and image folders (the detection pass), else none; file: gmc.txt (an error where there is
    # none); frames: estimated from the frames (det.txt folders with images too); none: a static
    # camera (not "off", which YAML 1.1 read as false).
    source: Literal["auto", "none", "file", "frames"] = "auto"
    width: int = 320               # px: frames are downscaled to this width to estimate
    max_corners: int = 150         # features tracked per frame
    min_inliers: int = 12          # fewer RANSAC inliers: the identity, counted
    ransac_threshold: float = 1.0  # px at the downscaled width
    still_frames: int = 10         # estimates in a row under still_px that find the camera still (0: never)
    still_px: float = 1.0          # px at full size: the most any frame corner may move on a still camera
    still_check: int = 5           # a still camera: every still_check-th frame is estimated


@dataclass(frozen=True)
class CameraMotion:
    """A sequence's camera motion. warps [L, 2, 3] float64 (row f - 1: frame f - 1 -> f);
    fallbacks: frames estimated as the identity for want of texture; seconds: estimation time;
    still: frames not estimated, the camera found still."""

    warps: np.ndarray
    source: str                    # "file" or "frames"
    fallbacks: int = 0
    seconds: float = 0.0
    still: int = 0

    def between(self, before: int, after: int) -> np.ndarray:
        """The map [2, 3] from frame ``before``'s pixels to frame ``after``'s (1-based, before <=
        after): the maps of the frames in between composed."""
        total = np.eye(3)
        for f in range(before + 1, after + 1):
            total = np.vstack([self.warps[f - 1], [0, 0, 1]]) @ total
        return total[:2]

    def record(self) -> dict:
        """What summary.json says of it."""
        return {"source": self.source, "frames": len(self.warps), "identity_fallbacks": self.fallbacks,
                "still_not_estimated": self.still,
                "seconds": round(self.seconds, 4)}


class FrameMotion:
    """Estimates, frame after frame, the map from the previous frame to this one.

    ``shrink(image)`` downscales a BGR frame [H, W, 3] to the grey frame the estimate uses (so
    that frames waiting for their detections are kept small); ``add(small, people)`` then takes
    it, in frame order, with the people to mask out (tlwh [N, 4] px at full size, may be empty),
    and appends the 2x3 map from the previous frame's pixels to this frame's to ``warps`` (the
    identity for the first frame, and for a frame without enough texture, counted). Frames
    may be left out (detecting every n-th frame): ``frames`` says how many this one is after
    the previous one, and the map spans them (in the last of their rows; the others identity,
    so that ``CameraMotion.between`` of two frames added is that map)."""

    def __init__(self, params: CameraMotionParams = CameraMotionParams(), first_frame: int = 1):
        self.params = params
        self.warps = [IDENTITY] * (first_frame - 1)   # frames before the first: no motion known
        self.previous = None          # (grey, mask) of the last frame estimated, downscaled
        self.scale = 1.0
        self.fallbacks = 0
        self.shrink_seconds = self.add_seconds = 0.0   # apart: shrink and add may run on two threads
        self.quiet = 0                # estimates in a row that found the camera still
        self.skipped = 0              # frames since the last estimate, a still camera's
        self.not_estimated = 0        # frames not estimated, the camera found still

    def shrink(self, image: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        self.scale = min(1.0, self.params.width / image.shape[1])
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        if self.scale < 1.0:
            grey = downscale(grey, (round(image.shape[1] * self.scale), round(image.shape[0] * self.scale)))
        self.shrink_seconds += time.perf_counter() - start
        return grey

    def add(self, small: np.ndarray, people: np.ndarray, frames: int = 1) -> np.ndarray:
        start = time.perf_counter()
        p = self.params
        still = p.still_frames > 0 and self.quiet >= p.still_frames
        if still and self.skipped + frames < p.still_check:       # a still camera between its checks
            self.skipped += frames
            self.not_estimated += frames
            self.warps += [IDENTITY] * frames
            self.add_seconds += time.perf_counter() - start
            return IDENTITY
        current = (small, _mask(small.shape, np.asarray(people, np.float64).reshape(-1, 4) * self.scale))
        if self.previous is None:
            warp = IDENTITY
        else:
            fallbacks = self.fallbacks
            warp = self._estimate(self.previous, current)
            found = self.fallbacks == fallbacks            # a frame without texture says nothing of stillness
            self.quiet = self.quiet + 1 if found and _largest_shift(warp, small.shape, self.scale) < p.still_px else 0
        self.previous, self.skipped = current, 0
        self.warps += [IDENTITY] * (frames - 1) + [warp]
        self.add_seconds += time.perf_counter() - start
        return warp

    def pass_over(self, frames: int) -> None:
        """Frames after the last one added whose motion is not estimated (after a sequence's
        last detected frame): the identity for each."""
        self.warps += [IDENTITY] * frames

    def result(self) -> CameraMotion:
        return CameraMotion(np.array(self.warps).reshape(-1, 2, 3), "frames", self.fallbacks,
                            self.shrink_seconds + self.add_seconds, self.not_estimated)

    def _estimate(self, previous, current):
        (before, mask), (after, _) = previous, current
        p = self.params
        corners = cv2.goodFeaturesToTrack(before, p.max_corners, 0.01, 4, mask=mask, blockSize=3)
        fitted = None
        if corners is not None and len(corners) >= p.min_inliers:
            moved, found, _ = cv2.calcOpticalFlowPyrLK(before, after, corners, None, winSize=LK_WINDOW)
            ok = found.ravel() == 1
            if ok.sum() >= p.min_inliers:
                fitted, inliers = cv2.estimateAffinePartial2D(corners[ok], moved[ok], method=cv2.RANSAC,
                                                              ransacReprojThreshold=p.ransac_threshold)
                if fitted is not None and (inliers is None or inliers.sum() < p.min_inliers):
                    fitted = None
        if fitted is None or not np.isfinite(fitted).all():
            self.fallbacks += 1
            return IDENTITY
        fitted = fitted.astype(np.float64)
        fitted[:, 2] /= self.scale            # the shift in full-resolution pixels
        return fitted


def downscale(grey: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A grey image [H, W] -> [h, w] (``size`` (w, h), smaller): averaged over blocks of the
    largest whole factor first, then bilinear for the rest. OpenCV's area resize by a whole
    factor is a block mean, several times cheaper than by a fractional one (768x576 -> 320x240:
    0.16 against 1.96 ms; with the grey conversion 0.4-0.55 against 2.7 ms, docs/performance.md),
    and what is left is less than a factor of two, which bilinear resamples without aliasing."""
    factor = min(grey.shape[1] // size[0], grey.shape[0] // size[1])
    if factor > 1:
        grey = cv2.resize(grey, (grey.shape[1] // factor, grey.shape[0] // factor), interpolation=cv2.INTER_AREA)
    if grey.shape[::-1] == tuple(size):
        return grey
    return cv2.resize(grey, size, interpolation=cv2.INTER_LINEAR)


def _largest_shift(warp: np.ndarray, shape, scale: float) -> float:
    """The most a corner of the full-size frame moves under ``warp`` (px); shape, scale: the
    downscaled frame's and its scale."""
    h, w = shape[0] / scale, shape[1] / scale
    corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], np.float64)
    return float(np.abs(corners @ (warp - IDENTITY).T).max())


def _mask(shape, people):
    """uint8 mask [h, w]: 255 where corners may be taken -- not within 2% of the border, not
    on a person (their boxes, scaled to the frame)."""
    h, w = shape
    mask = np.zeros(shape, np.uint8)
    mask[int(0.02 * h):int(0.98 * h), int(0.02 * w):int(0.98 * w)] = 255
    for x, y, bw, bh in people:
        if np.isfinite([x, y, bw, bh]).all():
            mask[max(int(y), 0):max(int(y + bh) + 1, 0), max(int(x), 0):max(int(x + bw) + 1, 0)] = 0
    return mask


def estimate(frames, people, params: CameraMotionParams = CameraMotionParams(),
             first_frame: int = 1) -> CameraMotion:
    """A sequence's ``CameraMotion`` from its (frame number, BGR image) pairs in order, from
    ``first_frame`` up without gaps, and ``people(number)``: the tlwh boxes [N, 4] to mask out
    of that frame."""
    estimator = FrameMotion(params, first_frame)
    for number, image in frames:
        estimator.add(estimator.shrink(image), people(number))
    return estimator.result()
