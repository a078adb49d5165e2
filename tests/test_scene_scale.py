"""``--input-scale auto`` (the default): the detector's input scale chosen from a scene's
first batch, so that small people are found and every other scene runs as at scale 1."""

import json

import cv2
import numpy as np
import pytest

from mptjax.cli import main
from mptjax.detect import FrameDetections, SceneScale, load_detector
from mptjax.detect.scene_scale import scale_for
from mptjax.io.frames import FrameSource
from mptjax.runs.detection import DetectionTiming, detect_frames


@pytest.mark.parametrize("heights, frame, scale", [
    ([80.0] * 5, (576, 768), 1.0),          # PETS09's people at its own size: as before
    ([30.0] * 5, (576, 768), 1.5),          # 48 / 30 = 1.6, in quarter steps down
    ([36.0] * 5 + [200.0], (576, 768), 1.25),   # the median, not the mean
    ([20.0] * 5, (576, 768), 2.0),          # at most 2x
    ([10.0] * 5, (1080, 1920), 1.0),        # the long side stays <= 1920 px
    ([12.0] * 2, (576, 768), 1.0),          # too few people to tell
])
def test_the_scale_brings_the_median_person_to_the_target_height(heights, frame, scale):
    assert scale_for(heights, frame) == scale


class _Fake:
    """A detector that finds five people 30 px tall, and remembers the scales asked for."""

    name, classes = "fake", ("person",)

    def __init__(self, scale=1.0, asked=None):
        self.scale, self.asked = scale, [] if asked is None else asked

    def with_input_scale(self, scale):
        return _Fake(scale, self.asked)

    def __call__(self, images, bgr=True):
        self.asked.append(self.scale)
        boxes = np.tile(np.array([[10.0, 10.0, 20.0, 40.0]], np.float32), (len(images), 5, 1))
        return FrameDetections(boxes, np.full((len(images), 5), 0.9, np.float32),
                               np.zeros((len(images), 5), np.int32), np.ones((len(images), 5), bool))


def test_a_scene_is_detected_at_its_chosen_scale_from_its_first_batch_on():
    images = np.zeros((2, 576, 768, 3), np.uint8)
    scene = SceneScale(_Fake())
    scene(images)
    scene(images)
    assert scene.chosen == 1.5 and scene.inner.asked == [1.0, 1.5, 1.5]   # the first batch again, rescaled
    assert scene.for_scene().chosen is None


class _SmallerLater(_Fake):
    """Five people 40 px tall in frames 1-8 (1x), 30 px later (1.5x); the frame number is the
    images' pixel value."""

    def with_input_scale(self, scale):
        return _SmallerLater(scale, self.asked)

    def __call__(self, images, bgr=True):
        found = super().__call__(images, bgr)
        tall = np.asarray([40.0 if image[0, 0, 0] <= 8 else 30.0 for image in images], np.float32)
        found.boxes[..., 3] = found.boxes[..., 1] + tall[:, None]
        return found


def _numbered_frames(folder, count):
    """A FrameSource of ``count`` images whose pixels hold their frame number."""
    paths = []
    for number in range(1, count + 1):
        paths.append(folder / f"{number:06d}.png")
        cv2.imwrite(str(paths[-1]), np.full((64, 64, 3), number, np.uint8))
    return FrameSource("scene", images=tuple(paths))


@pytest.mark.parametrize("every", [1, 3])
def test_every_nth_frame_gets_the_scale_of_every_frame(tmp_path, every):
    # Frames 1, 4, ..., 22 (a first batch of every third frame) would choose 1.5x: their median
    # person is 30 px; frames 1-8, what detecting every frame chooses on, give 1x.
    scene, timing = SceneScale(_SmallerLater()), DetectionTiming()
    rows = list(detect_frames(scene, _numbered_frames(tmp_path, 24), batch_size=8, timing=timing, every=every))
    assert scene.chosen == 1.0
    assert [number for number, _, _ in rows] == list(range(1, 25, every))
    assert timing.frames == len(rows)                        # the frames it chose on are not counted


def test_a_range_past_the_end_leaves_the_choice_and_the_error_to_the_pass(tmp_path):
    scene = SceneScale(_SmallerLater())
    assert list(detect_frames(scene, _numbered_frames(tmp_path, 4), first=10, batch_size=8, every=3)) == []
    assert scene.chosen is None and scene.inner.asked == []


def test_detectors_of_one_input_size_take_auto_as_their_size():
    assert not isinstance(load_detector("faster_rcnn", input_scale="auto"), SceneScale)


def test_a_run_records_the_scale_its_scene_chose(tmp_path, pets_video, weights_cache, monkeypatch):
    monkeypatch.setenv("MPTJAX_CACHE", str(weights_cache))
    out = tmp_path / "run"
    assert main(["track", str(pets_video), "--frames", "1-8", "--out", str(out), "--quiet"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["spec"]["detector"]["input_scale"] == "auto"
    assert record["timing"]["detection"]["PETS09-S2L1"]["input_scale"] == 1.0      # its people are ~80 px
