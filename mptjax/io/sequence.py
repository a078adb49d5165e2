"""Sequences to track: a MOTChallenge sequence folder read into a ``MotSequence``, and the
frame ranges (``--frames FIRST-LAST``) that pick part of one."""

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mptjax.errors import UserError
from mptjax.io import mot
from mptjax.io.camera_motion import CameraMotion
from mptjax.io.frames import FrameSource, FrameSourceError, open_source


class SequenceError(UserError, ValueError):
    """A sequence folder that cannot be tracked; the message names the folder and file."""


@dataclass(frozen=True)
class MotSequence:
    """One stream's input: its detections, and optionally its frames and ground truth."""

    name: str
    info: mot.SeqInfo
    detections: mot.Detections
    gt_path: Path | None
    first_frame: int = 1
    last_frame: int = 0          # inclusive; 0 until set from the sequence length
    images: FrameSource | None = None   # the frames (img1/ or a video), when there are any
    frame_step: int = 1          # detections every frame_step-th frame (``runs.detection``)
    camera_motion: CameraMotion | None = None   # from gmc.txt or the frames; None: not known

    @property
    def num_frames(self) -> int:
        return self.last_frame - self.first_frame + 1


def parse_frame_range(text: str) -> tuple[int, int | None]:
    """'1-397' -> (1, 397); '301-' -> (301, None)."""
    first, sep, last = text.partition("-")
    try:
        first = int(first)
        last = int(last) if last else None
    except ValueError:
        raise SequenceError(f"--frames {text!r}: expected FIRST-LAST, e.g. 1-397") from None
    if first < 1:
        raise SequenceError(f"--frames {text!r}: frames are numbered from 1 (e.g. 1-397)")
    if not sep:
        raise SequenceError(f"--frames {text!r}: expected FIRST-LAST, e.g. {first}-{first} for one frame "
                            f"or {first}- for all from it")
    if last is not None and last < first:
        raise SequenceError(f"--frames {text!r}: expected FIRST-LAST with 1 <= FIRST <= LAST")
    return first, last


def frame_span(frames: tuple[int, int | None] | None, length: int) -> tuple[int, int]:
    """An optional (first, last or None) range -> (first, last) within 1..length."""
    first, last = frames or (1, length)
    return first, length if last is None else min(last, length)


def frame_count(source, frames: tuple[int, int | None] | None = None, video=None) -> int | None:
    """How many frames of SOURCE the range picks (``frame_span`` over its length: a sequence
    folder's seqinfo.ini, else the images or the video's container), or None where that cannot
    be told; never an error (reading the source reports those)."""
    try:
        ini = Path(source) / "seqinfo.ini"
        length = mot.read_seqinfo(ini).length if ini.is_file() else open_source(source, video=video).length()
    except (OSError, ValueError):
        return None
    if length is None:
        return None
    first, last = frame_span(frames, length)
    return max(0, last - first + 1)


def frame_rate(source, video=None) -> float:
    """SOURCE's frames a second: a sequence folder's seqinfo.ini, else the video's container
    (``FrameSource.frame_rate``: 25 where it says nothing)."""
    ini = Path(source) / "seqinfo.ini"
    return mot.read_seqinfo(ini).frame_rate if ini.is_file() else open_source(source, video=video).frame_rate()


def _check_video(video, images: FrameSource, info: mot.SeqInfo, ini: Path) -> None:
    """A --video for a sequence folder must be its frames: of seqinfo.ini's size (else the
    detections' boxes would crop other pixels: an error) and, said in one line, not shorter."""
    size = images.frame_size()
    if size and info.width and info.height and size != (info.width, info.height):
        raise SequenceError(f"--video {video}: its frames are {size[0]}x{size[1]}, but {ini} says "
                            f"{info.width}x{info.height}: the detections' boxes would not match its pixels")
    length = images.length()
    if length is not None and length < info.length:
        warnings.warn(f"--video {video}: {length} frames, but {ini} says seqLength={info.length}: frames after "
                      f"{length} have no pixels (appearance, drawing)", stacklevel=3)


def _warn_if_larger_than_the_frame(path, dets: mot.Detections, info: mot.SeqInfo) -> None:
    """One line for detections more than twice the frame's width or height (seqinfo.ini's
    imWidth / imHeight): valid input, but probably not what was meant; they are kept."""
    if not len(dets) or not (info.width and info.height):
        return
    large = (dets.tlwh[:, 2] > 2 * info.width) | (dets.tlwh[:, 3] > 2 * info.height)
    if large.any():
        w, h = dets.tlwh[np.argmax(large), 2:4]
        warnings.warn(f"{path}: {int(large.sum())} detection(s) more than twice the {info.width}x{info.height} "
                      f"frame (the first: {w:g} x {h:g} px, frame {dets.frames[np.argmax(large)]}); kept as they are",
                      stacklevel=3)


def load_sequence(seq_dir, frames=None, detections=None, video=None) -> MotSequence:
    """Read a MOTChallenge sequence folder.

    frames: optional (first, last) to track a part of the sequence (last None: to the end).
    detections: optional path to a det file other than ``SEQ_DIR/det/det.txt``.
    video: the sequence's frames as a video, for folders without ``img1/`` (appearance).
    A ``gmc.txt`` beside ``seqinfo.ini`` is read as the sequence's camera motion.
    """
    seq_dir = Path(seq_dir)
    if seq_dir.is_file():
        raise SequenceError(f"{seq_dir}: a file, not a sequence folder (seqinfo.ini, det/det.txt); videos and "
                            "image folders are tracked by `mptjax track`, with a detector")
    if not seq_dir.is_dir():
        raise SequenceError(f"{seq_dir}: no such sequence folder")
    ini = seq_dir / "seqinfo.ini"
    if not ini.is_file():
        raise SequenceError(f"{seq_dir}: no seqinfo.ini (is this a MOTChallenge sequence folder?)")
    info = mot.read_seqinfo(ini)
    det_path = Path(detections) if detections else seq_dir / "det" / "det.txt"
    if not det_path.is_file():
        raise SequenceError(f"{seq_dir}: no detections at {det_path}")
    dets = mot.read_detections(det_path)
    _warn_if_larger_than_the_frame(det_path, dets, info)
    if len(dets) and dets.frames.max() > info.length:
        raise SequenceError(f"{det_path}: detections for frame {dets.frames.max()}, but "
                            f"{ini} says seqLength={info.length}")
    first, asked = frames or (1, None)
    if first > info.length:
        raise SequenceError(f"{seq_dir}: --frames {first}-{asked or ''} starts past the sequence's "
                            f"{info.length} frames")
    last = info.length if asked is None else min(asked, info.length)
    if asked is not None and asked > info.length:
        warnings.warn(f"{seq_dir}: --frames {first}-{asked} asked, but the sequence ends at frame "
                      f"{info.length}: tracking {first}-{last}", stacklevel=2)
    gt = seq_dir / "gt" / "gt.txt"
    try:
        images = open_source(seq_dir, video=video)
    except FrameSourceError:
        if video is not None:
            raise
        images = None   # motion-only tracking needs no frames
    if video is not None:
        _check_video(video, images, info, ini)
    gmc = seq_dir / "gmc.txt"
    motion = CameraMotion(mot.read_camera_motion(gmc, info.length), "file") if gmc.is_file() else None
    return MotSequence(info.name or seq_dir.name, info, dets, gt if gt.is_file() else None,
                       first, last, images, camera_motion=motion)
