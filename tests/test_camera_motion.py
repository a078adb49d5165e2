"""Camera-motion compensation: the warp of the filter, the estimate from frames, gmc.txt, and
the tracker keeping people through a pan."""

import cv2
import jax
import numpy as np
import pytest

from mptjax import config
from mptjax.cli import main
from mptjax.core import kalman
from mptjax.detect.detector import FrameDetections
from mptjax.io import mot
from mptjax.io.camera_motion import CameraMotion, CameraMotionParams, FrameMotion, downscale, estimate
from mptjax.io.frames import open_source
from mptjax.io.sequence import MotSequence
from mptjax.runs.batch import track_sequences
from mptjax.runs.detection import detect_frames
from mptjax.tracker import Tracker, resident
from mptjax.tracker.inputs import DetectedFrame

warp = jax.jit(kalman.warp)


def _similarity(angle_deg, scale, tx, ty):
    a = np.deg2rad(angle_deg)
    return np.array([[scale * np.cos(a), -scale * np.sin(a), tx], [scale * np.sin(a), scale * np.cos(a), ty]])


def _random_tracks(rng, n):
    mean = np.c_[rng.uniform(0, 600, (n, 2)), rng.uniform(0.3, 0.6, n), rng.uniform(50, 200, n),
                 rng.normal(0, 3, (n, 2)), rng.normal(0, 1e-3, n), rng.normal(0, 1, n)]
    cov = np.stack([rng.uniform(1, 30, (n, 4)), rng.uniform(-1, 1, (n, 4)), rng.uniform(1, 5, (n, 4))], 1)
    return mean, cov


@pytest.mark.parametrize("box", kalman.BOXES)
def test_warp_is_the_full_transform_on_each_axis(box):
    """Against J P J^T of the 8x8 covariance, J the map's Jacobian on (cx, cy, a, h) -- or
    (cx, cy, w, h) -- and their velocities: the mean exactly, each axis' 2x2 block exactly,
    and -- without rotation -- the whole matrix (no correlation is dropped)."""
    rng = np.random.default_rng(0)
    for angle in (0.0, 0.4):
        transform = _similarity(angle, 1.03, 12.5, -7.0)
        mean, cov = _random_tracks(rng, 5)
        new_mean, new_cov = jax.jit(kalman.warp, static_argnames="box")(
            mean[None], cov[None], transform[None], np.ones((1, 5), bool), box=box)
        s = np.sqrt(np.linalg.det(transform[:, :2]))
        block = np.eye(4)
        block[:2, :2], block[3, 3] = transform[:, :2], s
        block[2, 2] = 1.0 if box == "xyah" else s             # an aspect is scale-free, a width is not
        jac = np.kron(np.eye(2), block)                       # positions, then velocities
        for t in range(5):
            want_mean = jac @ mean[t] + np.r_[transform[:, 2], 0, 0, 0, 0, 0, 0]
            np.testing.assert_allclose(new_mean[0, t], want_mean, rtol=1e-5, atol=1e-3)
            want = jac @ np.asarray(kalman.full_covariance(cov[t])) @ jac.T
            got = np.asarray(kalman.full_covariance(new_cov[0, t]))
            axes = np.kron(np.ones((2, 2)), np.eye(4)).astype(bool)   # each axis with its velocity
            np.testing.assert_allclose(got[axes], want[axes], rtol=1e-5, atol=1e-6)
            if angle == 0.0:
                np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
            np.testing.assert_array_equal(got, got.T)
            assert np.all(np.linalg.eigvalsh(got) > 0)


def test_warp_leaves_masked_slots_and_the_identity_leaves_everything():
    rng = np.random.default_rng(1)
    mean, cov = _random_tracks(rng, 4)
    mask = np.array([[True, False, True, False]])
    moved, moved_cov = warp(mean[None], cov[None], _similarity(1, 1.1, 5, 5)[None], mask)
    np.testing.assert_array_equal(moved[0, ~mask[0]], np.float32(mean[~mask[0]]))
    same, same_cov = warp(mean[None], cov[None], np.eye(2, 3)[None], np.ones((1, 4), bool))
    np.testing.assert_allclose(same[0], mean, rtol=1e-6)
    np.testing.assert_allclose(same_cov[0], cov, rtol=1e-6)


def _textured(rng, height=900, width=1200):
    noise = cv2.GaussianBlur((rng.random((height, width)) * 255).astype(np.uint8), (0, 0), 3)
    return cv2.cvtColor(cv2.normalize(noise, None, 0, 255, cv2.NORM_MINMAX), cv2.COLOR_GRAY2BGR)


def _map_error(est, true, width, height):
    """Largest distance, in px, between where est and true send the frame's corners and centre."""
    points = np.array([[0, 0, 1], [width, 0, 1], [0, height, 1], [width, height, 1], [width / 2, height / 2, 1]])
    return np.abs(points @ est.T - points @ true.T).max()


@pytest.mark.parametrize("width, height", [(640, 480), (768, 576)])   # shrunk by 2, by 2.4 (block mean, then bilinear)
def test_a_synthetic_pan_is_recovered_within_half_a_pixel(width, height):
    rng = np.random.default_rng(2)
    scene = _textured(rng)
    # The camera pans, tilts, rolls and zooms a little each frame (sub-pixel shifts included);
    # a "person" -- a bright block moving against the pan -- is masked out by its box.
    views = [_similarity(0.25 * k, 1 + 0.004 * k, -150 - 7.3 * k, -120 - 3.1 * k) for k in range(8)]
    frames, people = [], {}
    for k, view in enumerate(views):
        image = cv2.warpAffine(scene, view, (width, height))
        x = 100 + 25 * k
        image[200:400, x:x + 80] = 255 - image[200:400, x:x + 80]
        frames.append((k + 1, image))
        people[k + 1] = np.array([[x, 200, 80, 200]], float)
    motion = estimate(frames, people.__getitem__)
    assert motion.warps.shape == (8, 2, 3) and motion.fallbacks == 0
    np.testing.assert_array_equal(motion.warps[0], np.eye(2, 3))
    for k in range(1, 8):
        true = (np.vstack([views[k], [0, 0, 1]]) @ np.linalg.inv(np.vstack([views[k - 1], [0, 0, 1]])))[:2]
        assert _map_error(motion.warps[k], true, width, height) < 0.5
    composed = (np.vstack([views[7], [0, 0, 1]]) @ np.linalg.inv(np.vstack([views[4], [0, 0, 1]])))[:2]
    assert _map_error(motion.between(5, 8), composed, width, height) < 1.0


def test_downscale_is_a_block_mean_then_bilinear_close_to_an_area_resize():
    rng = np.random.default_rng(5)
    grey = cv2.cvtColor(_textured(rng, 576, 768), cv2.COLOR_BGR2GRAY)
    blocks = grey.reshape(288, 2, 384, 2).mean(axis=(1, 3))
    np.testing.assert_allclose(downscale(grey, (384, 288)), blocks, atol=0.5)      # a whole factor: its mean
    small = downscale(grey, (320, 240))
    assert small.shape == (240, 320) and small.dtype == np.uint8
    area = cv2.resize(grey, (320, 240), interpolation=cv2.INTER_AREA)
    assert np.abs(small.astype(int) - area).mean() < 2.0
    assert downscale(grey, (768, 576)) is grey                                         # nothing to do


class _FixedBoxes:
    """A detector that finds the same person in every frame (the detection pass's plumbing)."""

    name, classes = "fixed", ("person",)

    def __call__(self, images, bgr=True):
        n = len(images)
        return FrameDetections(np.tile([[100.0, 200.0, 180.0, 400.0]], (n, 1, 1)), np.full((n, 1), 0.9),
                               np.zeros((n, 1), int), np.ones((n, 1), bool))


def test_the_detection_pass_estimates_every_decoded_frame_detecting_every_third(tmp_path):
    rng = np.random.default_rng(3)
    scene, views = _textured(rng), [_similarity(0, 1, -100 - 6 * k, -90 - 2 * k) for k in range(10)]
    for k, view in enumerate(views):
        cv2.imwrite(str(tmp_path / f"{k + 1:06d}.png"), cv2.warpAffine(scene, view, (640, 480)))
    motion = FrameMotion(CameraMotionParams())
    detected = [n for n, _, _ in detect_frames(_FixedBoxes(), open_source(tmp_path), batch_size=2, every=3,
                                               motion=motion)]
    assert detected == [1, 4, 7, 10]
    result = motion.result()
    assert result.warps.shape == (10, 2, 3) and result.fallbacks == 0
    np.testing.assert_allclose(result.between(1, 4)[:, 2], [-18, -6], atol=0.5)


def test_frames_without_texture_fall_back_to_the_identity_and_are_counted():
    flat = np.full((480, 640, 3), 128, np.uint8)
    motion = estimate([(k, flat) for k in range(1, 5)], lambda n: np.zeros((0, 4)))
    assert motion.fallbacks == 3                         # every frame after the first
    np.testing.assert_array_equal(motion.warps, np.broadcast_to(np.eye(2, 3), (4, 2, 3)))
    assert motion.record()["identity_fallbacks"] == 3


def _walker_under_a_jerky_pan(frames=30):
    """One person walking 3 px a frame while the camera jumps 45 px a frame in frames 11-15:
    (detections per frame [1, 5], camera maps [frames, 2, 3])."""
    shifts = np.where((np.arange(frames) >= 10) & (np.arange(frames) < 15), -45.0, 0.0)
    warps = np.broadcast_to(np.eye(2, 3), (frames, 2, 3)).copy()
    warps[:, 0, 2] = shifts
    warps[0] = np.eye(2, 3)
    x = 300 + 3 * np.arange(frames) + np.cumsum(shifts)
    dets = [np.array([[x[k], 200.0, 40.0, 100.0, 0.9]]) for k in range(frames)]
    return dets, warps


def _ids(rows):
    return set(np.concatenate(rows)[:, 1].astype(int).tolist())


def test_a_track_kept_through_a_pan_that_breaks_it_without_compensation():
    dets, warps = _walker_under_a_jerky_pan()
    compensated, plain = Tracker(), Tracker()
    with_cmc = [compensated.step([d], warps=w[None]) for d, w in zip(dets, warps)] + [compensated.finish()]
    without = [plain.step([d]) for d in dets] + [plain.finish()]
    assert len(_ids([r[0] for r in with_cmc])) == 1
    assert len(_ids([r[0] for r in without])) > 1
    assert sum(len(r[0]) for r in with_cmc) == len(dets)


def _walker_sequence(frame_step, motion):
    """The jerky-pan walker as a sequence of 30 frames detected every frame_step-th frame."""
    dets, warps = _walker_under_a_jerky_pan()
    detected = [k for k in range(30) if k % frame_step == 0]
    table = mot.Detections(np.array([k + 1 for k in detected]), np.array([dets[k][0, :4] for k in detected]),
                           np.full(len(detected), 0.9), None)
    return MotSequence("walker", mot.SeqInfo("walker", 10.0, 30), table, None, 1, 30, None, frame_step,
                       CameraMotion(warps, "file") if motion else None)


@pytest.mark.parametrize("frame_step", [1, 3])
def test_the_pipeline_composes_the_motion_of_skipped_frames(frame_step):
    """Detecting every 3rd frame, the step from frame k to k + 3 moves the tracks by the three
    frames' maps composed: one identity through the pan, several without camera motion."""
    cfg = config.load(None, ["tracker.n_init=2"])
    with_cmc, _ = track_sequences([_walker_sequence(frame_step, True)], cfg, progress=None)
    without, _ = track_sequences([_walker_sequence(frame_step, False)], cfg, progress=None)
    assert len(set(with_cmc["walker"][:, 1])) == 1 and len(with_cmc["walker"]) == 30
    assert len(set(without["walker"][:, 1])) > 1


@pytest.mark.slow
def test_host_and_device_loops_agree_with_camera_motion():
    rng = np.random.default_rng(5)
    streams = 3
    people = rng.uniform([50, 50], [550, 350], (streams, 6, 2))
    steps = []
    for k in range(40):
        warps = np.stack([_similarity(rng.normal(0, 0.2), 1 + rng.normal(0, 0.005), *rng.normal(0, 8, 2))
                          for _ in range(streams)])
        warps[0] = np.eye(2, 3)                         # a static stream beside moving ones
        people = people @ warps[:, :, :2].transpose(0, 2, 1) + warps[:, None, :, 2] + rng.normal(0, 2, people.shape)
        seen = rng.random((streams, 6)) > 0.15
        dets = [np.c_[p[s], np.full((s.sum(), 2), [40.0, 100.0]), rng.uniform(0.5, 1, s.sum())]
                for p, s in zip(people, seen)]
        steps.append(DetectedFrame(dets, warps=warps.astype(np.float32)))
    host = Tracker(num_streams=streams)
    host_rows = [[] for _ in range(streams)]
    for step in steps:
        for s, out in enumerate(host.step(*step)):
            host_rows[s].append(out)
    for s, out in enumerate(host.finish()):
        host_rows[s].append(out)
    ran = resident.run(Tracker(num_streams=streams).program, steps, chunk=16)
    assert ran.steps == len(steps)
    for want, got in zip(host_rows, ran.finished(), strict=True):
        assert len(np.concatenate(want))
        np.testing.assert_array_equal(got, np.concatenate(want))


def test_bad_warps_are_a_clear_error():
    tracker = Tracker(num_streams=2)
    with pytest.raises(ValueError, match=r"warps must be \[2, 2, 3\]"):
        tracker.step([np.zeros((0, 5))] * 2, warps=np.eye(2, 3)[None])
    with pytest.raises(ValueError, match="non-finite"):
        tracker.step([np.zeros((0, 5))] * 2, warps=np.full((2, 2, 3), np.nan))


GMC = "0\t1.0\t0.0\t0.0\t0.0\t1.0\t0.0\n1\t1.01\t-0.002\t2.5\t0.002\t1.01\t-2.0\n2\t1.0\t0.0\t-1.0\t0.0\t1.0\t0.5\n"


def test_gmc_file_reads_as_maps_into_each_frame(tmp_path):
    path = tmp_path / "gmc.txt"
    path.write_text(GMC)
    warps = mot.read_camera_motion(path, 3)
    assert warps.shape == (3, 2, 3)
    np.testing.assert_array_equal(warps[1], [[1.01, -0.002, 2.5], [0.002, 1.01, -2.0]])
    both = CameraMotion(warps, "file").between(1, 3)
    np.testing.assert_allclose(both, (np.vstack([warps[2], [0, 0, 1]]) @ np.vstack([warps[1], [0, 0, 1]]))[:2])


@pytest.mark.parametrize("text, length, message", [
    (GMC, 4, "3 lines, but the sequence has 4 frames"),
    (GMC.replace("2.5", "x"), 3, ":2: field 'tx' is not a finite number: 'x'"),
    (GMC.replace("-1.0", "nan"), 3, ":3: field 'tx' is not a finite number: 'nan'"),
    (GMC.replace("1\t1.01\t-0.002\t2.5\t0.002\t1.01", "1\t0\t0\t2.5\t0\t0"), 3, ":2: the map is singular"),
    (GMC.replace("\t0.5\n", "\n"), 3, ":3: expected 7 fields"),
    (GMC.replace("2\t1.0", "5\t1.0"), 3, ":3: field 'index' should be 2"),
])
def test_bad_gmc_files_name_file_and_line(tmp_path, text, length, message):
    path = tmp_path / "gmc.txt"
    path.write_text(text)
    with pytest.raises(mot.MotFormatError, match=message) as error:
        mot.read_camera_motion(path, length)
    assert str(path) in str(error.value)


def test_a_bad_gmc_file_is_one_line_through_the_cli(tmp_path, mot15, capsys):
    import shutil

    seq = shutil.copytree(mot15 / "TUD-Campus", tmp_path / "TUD-Campus")
    (seq / "gmc.txt").write_text(GMC)
    assert main(["track", str(seq), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("mptjax track: error:")]
    assert len(errors) == 1 and "gmc.txt: 3 lines, but the sequence has 71 frames" in errors[0]
    assert "Traceback" not in err


def test_asking_for_a_camera_motion_a_sequence_lacks_is_one_line(tmp_path, mot15, capsys):
    out = tmp_path / "out"
    assert main(["track", str(mot15 / "TUD-Campus"), "--out", str(out), "--quiet",
                 "--set", "camera_motion.source=file"]) == 2
    assert "camera_motion.source is 'file', but the sequence has no gmc.txt" in capsys.readouterr().err
    assert main(["track", str(mot15 / "TUD-Campus"), "--out", str(out), "--quiet",
                 "--set", "camera_motion.source=frames"]) == 2
    assert "has no frames" in capsys.readouterr().err



def test_a_sweeps_copies_of_a_sequence_share_one_estimate_from_frames(tmp_path, monkeypatch):
    import dataclasses

    from mptjax.io.camera_motion import CameraMotionParams
    from mptjax.runs import batch as pipeline

    rng = np.random.default_rng(4)
    scene = _textured(rng)
    for k in range(4):
        view = cv2.warpAffine(scene, _similarity(0, 1, -50 - 3 * k, -40), (320, 240))
        cv2.imwrite(str(tmp_path / f"{k + 1:06d}.png"), view)
    seq = dataclasses.replace(_walker_sequence(1, False), images=open_source(tmp_path), last_frame=4)
    calls = []
    real = pipeline.estimate
    monkeypatch.setattr(pipeline, "estimate", lambda *a, **k: calls.append(1) or real(*a, **k))
    copies = [dataclasses.replace(seq, name=f"{i}/walker") for i in range(3)]
    motions = pipeline.camera_motions(copies, CameraMotionParams(source="frames"))
    assert len(calls) == 1 and motions[0] is motions[1] is motions[2]
    np.testing.assert_allclose(motions[0].between(1, 4)[:, 2], [-9, 0], atol=0.5)


def test_a_still_camera_is_checked_every_few_frames_until_it_moves():
    """Five still estimates find the camera still: then every 4th frame is estimated (against
    the last one estimated), the others get the identity; the pan that starts at frame 13 is
    found at the check of frame 14, its map spanning frames 10-14, and every frame is
    estimated again from there."""
    rng = np.random.default_rng(5)
    scene, width, height = _textured(rng), 640, 480
    shifts = [0.0] * 12 + [3.0 * k for k in range(1, 11)]          # x offset of the view, frames 1-22
    frames = [(k + 1, cv2.warpAffine(scene, _similarity(0, 1, -200 - dx, -150), (width, height)))
              for k, dx in enumerate(shifts)]
    params = CameraMotionParams(still_frames=5, still_check=4)
    motion = estimate(frames, lambda n: np.zeros((0, 4)), params)
    skipped = [7, 8, 9, 11, 12, 13]
    assert motion.still == len(skipped) and motion.record()["still_not_estimated"] == len(skipped)
    for f in skipped:
        np.testing.assert_array_equal(motion.warps[f - 1], np.eye(2, 3))
    true = lambda a, b: _similarity(0, 1, -(shifts[b - 1] - shifts[a - 1]), 0)   # noqa: E731
    assert _map_error(motion.between(10, 14), true(10, 14), width, height) < 0.5
    for f in range(15, 23):                                           # moving: each frame its own estimate
        assert _map_error(motion.warps[f - 1], true(f - 1, f), width, height) < 0.5
    every = estimate(frames, lambda n: np.zeros((0, 4)), CameraMotionParams(still_frames=0))
    assert every.still == 0 and _map_error(every.between(1, 22), true(1, 22), width, height) < 1.0
