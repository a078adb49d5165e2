"""Face-assisted re-identification on images where faces are visible (Debian's opencv-doc
samples: messi5.jpg and the Megamind clip), and ID restoration on hand-made tracks."""

from pathlib import Path

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from mptjax.appearance.faces import FaceFinder, face_crop, lbp_descriptors, restore_ids

SAMPLES = Path("/usr/share/doc/opencv-doc/examples/data")


@pytest.fixture(scope="module")
def samples():
    if not (SAMPLES / "messi5.jpg").is_file():
        pytest.fail(f"OpenCV sample images not found in {SAMPLES}: apt-get install opencv-doc (make test does)")
    messi = cv2.imread(str(SAMPLES / "messi5.jpg"))
    capture = cv2.VideoCapture(str(SAMPLES / "Megamind.avi"))
    frames = [capture.read()[1] for _ in range(60)]
    return messi, frames


def _face(finder, image):
    h, w = image.shape[:2]
    return finder.find(image, (0, 0, w, h / finder.head_fraction))   # the whole image is "the head region"


@pytest.mark.external
def test_faces_are_found_and_told_apart(samples):
    messi, megamind = samples
    finder = FaceFinder(min_neighbors=4)
    face = _face(finder, messi)
    assert face is not None and face[2] >= 24
    cartoon_a, cartoon_b = (_face(finder, megamind[i]) for i in (10, 50))
    assert cartoon_a is not None and cartoon_b is not None
    brighter = cv2.convertScaleAbs(messi, alpha=1.2, beta=15)
    crops = [face_crop(messi, face), face_crop(brighter, face + (2, 1, 0, 0)),
             face_crop(megamind[10], cartoon_a), face_crop(megamind[50], cartoon_b)]
    d = np.asarray(lbp_descriptors(jnp.asarray(np.stack(crops))))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)
    sim = d @ d.T
    assert sim[0, 1] > sim[0, 2] and sim[0, 1] > sim[0, 3]      # same face beats another face
    assert sim[2, 3] > sim[0, 2]                                  # the cartoon matches itself better


def test_no_face_in_a_tiny_person():
    finder = FaceFinder()
    image = np.full((200, 200, 3), 127, np.uint8)
    assert finder.find(image, (10, 10, 6, 15)) is None


def test_restore_ids_continues_the_identity_whose_face_returns():
    rows = np.array([[f, 1, 0, 0, 10, 20, 1] for f in range(1, 11)]
                    + [[f, 2, 50, 0, 10, 20, 1] for f in range(1, 31)]
                    + [[f, 3, 5, 0, 10, 20, 1] for f in range(16, 26)], float)
    a, b = np.eye(4)[0], np.eye(4)[1]
    out, restored = restore_ids(rows, {1: a[None], 2: b[None], 3: a[None] * 0.99 + b[None] * 0.01})
    assert restored == {3: 1}
    assert set(out[out[:, 0] == 20][:, 1].astype(int)) == {1, 2}
    # a different face, or too long a gap, restores nothing
    assert restore_ids(rows, {1: a[None], 3: b[None]})[1] == {}
    assert restore_ids(rows, {1: a[None], 3: a[None]}, max_gap=3)[1] == {}


def test_faces_flag_needs_frames_and_reports_what_it_did(tmp_path, mot15, pets_video, capsys):
    import json

    from mptjax.cli import main

    pets = str(mot15 / "PETS09-S2L1")
    assert main(["track", pets, "--frames", "1-20", "--faces", "--out", str(tmp_path / "a"), "--quiet"]) == 2
    assert "--faces needs the frames" in capsys.readouterr().err
    assert main(["track", pets, "--frames", "1-20", "--faces", "--video", str(pets_video),
                 "--out", str(tmp_path / "b"), "--quiet"]) == 0
    faces = json.loads((tmp_path / "b" / "run.json").read_text())["faces"]["PETS09-S2L1"]
    assert faces["restored"] == {}          # PETS heads are a few pixels: no face, no change
