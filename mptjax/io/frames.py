"""Frame sources: a video file, a folder of images, or a MOTChallenge sequence folder.

Frames are numbered from 1 in decode order (MOTChallenge's convention) and come as uint8
BGR `[H, W, 3]`, as OpenCV decodes them. A sequence folder reads `img1/` (or the `imDir`
of its `seqinfo.ini`) when present, else the video passed as `video`.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from mptjax.errors import UserError
from mptjax.io.mot import read_seqinfo

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov", ".webm", ".mpg", ".mpeg")


class FrameSourceError(UserError, ValueError):
    """A source with no readable frames; the message names the file."""


@dataclasses.dataclass(frozen=True)
class FrameSource:
    """Where frames come from. `video` or `images` is set; `name` names the sequence."""

    name: str
    video: Path | None = None
    images: tuple[Path, ...] = ()

    def frames(self, first: int = 1, last: int | None = None,
               every: int = 1) -> Iterator[tuple[int, np.ndarray | None]]:
        """Yields (frame number, BGR image) for frames first..last (1-based, inclusive).

        every > 1: only frames first, first + every, ... are decoded; the others come as
        (number, None), passed over without their pixels (a video's are still demuxed and
        decoded by the codec, not converted). Every frame must have the first one's size: a
        different one is an error naming it.
        """
        shape = None
        for number, image in self._decode(first, last, every):
            if image is not None:
                if shape is None:
                    shape = image.shape
                elif image.shape != shape:
                    where = self.images[number - 1] if self.images else f"{self.video} frame {number}"
                    raise FrameSourceError(f"{where}: size {image.shape[1]}x{image.shape[0]} differs from "
                                           f"the first frame's {shape[1]}x{shape[0]}")
            yield number, image

    def _decode(self, first, last, every):
        if self.video is not None:
            yield from _video_frames(self.video, first, last, every)
            return
        for number, path in enumerate(self.images, 1):
            if number < first:
                continue
            if last is not None and number > last:
                return
            if (number - first) % every:
                yield number, None
                continue
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise FrameSourceError(f"{path}: not a readable image")
            yield number, image

    def length(self) -> int | None:
        """Frames in the source: the images, or what the video's container says (None if it
        does not say)."""
        if self.video is None:
            return len(self.images)
        return int(_container(self.video, cv2.CAP_PROP_FRAME_COUNT)[0]) or None

    def frame_size(self) -> tuple[int, int] | None:
        """(width, height) of the frames, as the video's container or the first image says;
        None where that cannot be told."""
        if self.video is None:
            image = cv2.imread(str(self.images[0]), cv2.IMREAD_UNCHANGED) if self.images else None
            return None if image is None else (image.shape[1], image.shape[0])
        size = tuple(int(v) for v in _container(self.video, cv2.CAP_PROP_FRAME_WIDTH, cv2.CAP_PROP_FRAME_HEIGHT))
        return size if all(size) else None

    def frame_rate(self, default: float = 25.0) -> float:
        """Frames per second of a video (as its container says), else `default`."""
        if self.video is None:
            return default
        fps = _container(self.video, cv2.CAP_PROP_FPS)[0]
        return float(fps) if fps > 0 else default


def _container(video: Path, *properties: int) -> tuple[float, ...]:
    """What a video's container says of ``properties`` (OpenCV's CAP_PROP_*), 0 where it says
    nothing (NaN included)."""
    capture = cv2.VideoCapture(str(video))
    values = tuple(capture.get(p) for p in properties)
    capture.release()
    return tuple(v if v and v == v else 0.0 for v in values)


def _video_frames(path: Path, first: int, last: int | None, every: int = 1):
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise FrameSourceError(f"{path}: not a readable video")
    try:
        number, expected = 0, int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        while last is None or number < last:
            wanted = number + 1 >= first and (number + 1 - first) % every == 0
            ok, image = capture.read() if wanted else (capture.grab(), None)
            if not ok:
                if number == 0:
                    raise FrameSourceError(f"{path}: no frame could be decoded")
                if number < expected:
                    warnings.warn(f"{path}: decoding stopped after frame {number}, but the container says "
                                  f"{expected} frames (a truncated or damaged file?)", stacklevel=2)
                return
            number += 1
            if number >= first:
                yield number, image
    finally:
        capture.release()


def _image_files(folder: Path) -> tuple[Path, ...]:
    return tuple(sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES))


def open_source(source: str | Path, video: str | Path | None = None) -> FrameSource:
    """A video file, an image folder, or a sequence folder (img1/ or `video`)."""
    source = Path(source)
    sequence = source.is_dir() and any((source / p).exists() for p in ("seqinfo.ini", "det", "img1"))
    if video is not None and not sequence and source.exists():
        raise FrameSourceError(f"--video {video}: names the frames of a sequence folder without img1/, but "
                               f"{source} is {'a video file' if source.is_file() else 'not a sequence folder'}")
    if source.is_file():
        if source.suffix.lower() not in VIDEO_SUFFIXES:
            raise FrameSourceError(f"{source}: not a video file (expected one of {', '.join(VIDEO_SUFFIXES)})")
        return FrameSource(source.stem, video=source)
    if not source.is_dir():
        raise FrameSourceError(f"{source}: no such file or folder")
    if sequence:
        im_dir = "img1"
        if (source / "seqinfo.ini").is_file():
            im_dir = read_seqinfo(source / "seqinfo.ini").im_dir
        if (source / im_dir).is_dir() and _image_files(source / im_dir):
            return FrameSource(source.name, images=_image_files(source / im_dir))
        if video is not None:
            if not Path(video).is_file():
                what = "a folder, not a video file" if Path(video).is_dir() else "no such video file"
                raise FrameSourceError(f"--video {video}: {what}")
            return FrameSource(source.name, video=Path(video))
        raise FrameSourceError(f"{source}: a sequence folder without {im_dir}/ images; pass --video PATH")
    images = _image_files(source)
    if not images:
        raise FrameSourceError(f"{source}: no images ({', '.join(IMAGE_SUFFIXES)}) in the folder")
    return FrameSource(source.name, images=images)

