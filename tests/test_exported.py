"""Traces kept across processes (``exported.kept``), the YOLOX forward's and the tracker's: the
same results as tracing them, read back instead of traced, keyed by what the trace depends on,
and a broken file traced again."""

import jax
import numpy as np
import pytest

from mptjax.detect.detector import YOLOXDetector
from mptjax.detect.weights import load_weights
from mptjax.io import exported


@pytest.fixture
def weights(yolox_cache):
    """The session's imported YOLOX-Nano (conftest's ``weights_cache``): (params, meta)."""
    return load_weights("yolox")


@pytest.fixture
def cache_on(tmp_path):
    """XLA's persistent cache pointed at tmp_path/xla, as the CLI points it at the user cache."""
    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "xla"))
    yield tmp_path / "exported"
    jax.config.update("jax_compilation_cache_dir", before)


def _frames():
    rng = np.random.default_rng(0)
    frames = np.full((2, 96, 128, 3), 90, np.uint8)
    frames[:, 20:80, 50:70] = rng.integers(0, 255, (2, 60, 20, 3), dtype=np.uint8)   # something to find
    return frames


def _detections(detector, frames):
    out = detector(frames)
    return out.boxes, out.scores, out.valid


def test_kept_trace_gives_the_traced_detections_and_is_read_back_not_traced(weights, cache_on, monkeypatch):
    params, meta = weights
    frames = _frames()
    jax.config.update("jax_compilation_cache_dir", None)
    assert exported.folder() is None                                  # no cache: nothing kept
    traced = _detections(YOLOXDetector(params, meta, score_threshold=0.0), frames)
    assert not cache_on.exists()
    jax.config.update("jax_compilation_cache_dir", str(cache_on.parent / "xla"))

    kept = _detections(YOLOXDetector(params, meta, score_threshold=0.0), frames)      # traces, keeps
    files = list(cache_on.glob("*.jaxexport"))
    assert len(files) == 1
    monkeypatch.setattr(exported.export, "export", lambda *a, **k: pytest.fail("traced again"))
    read_back = _detections(YOLOXDetector(params, meta, score_threshold=0.0), frames)  # a new process's view
    for a, b, c in zip(traced, kept, read_back, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert traced[2].any()


def test_another_shape_or_setting_is_another_file(weights, cache_on):
    params, meta = weights
    detector = YOLOXDetector(params, meta, score_threshold=0.0)
    detector(_frames())
    detector(_frames()[:1])                         # batch 1: another program
    YOLOXDetector(params, meta, score_threshold=0.0, max_detections=50)(_frames())
    assert len(list(cache_on.glob("*.jaxexport"))) == 3
    args = (jax.ShapeDtypeStruct((2, 96, 128, 3), np.uint8),)
    assert exported.key("a", args) != exported.key("b", args)
    assert exported.key("a", args) != exported.key("a", (jax.ShapeDtypeStruct((2, 96, 128, 3), np.float32),))


def test_a_broken_kept_trace_is_traced_again_and_replaced(weights, cache_on, monkeypatch):
    params, meta = weights
    want = _detections(YOLOXDetector(params, meta, score_threshold=0.0), _frames())
    (path,) = cache_on.glob("*.jaxexport")
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 3])                         # a crash mid-write, or a foreign file
    with pytest.warns(UserWarning, match="not a traced program"):
        got = _detections(YOLOXDetector(params, meta, score_threshold=0.0), _frames())
    for a, b in zip(want, got, strict=True):
        np.testing.assert_array_equal(a, b)
    monkeypatch.setattr(exported.export, "export", lambda *a, **k: pytest.fail("traced again"))
    again = _detections(YOLOXDetector(params, meta, score_threshold=0.0), _frames())   # replaced: it reads back
    np.testing.assert_array_equal(want[0], again[0])


def test_the_trackers_kept_traces_give_its_rows_and_are_read_back_not_traced(mot15, cache_on, monkeypatch):
    from mptjax import config
    from mptjax.core import association
    from mptjax.io.sequence import load_sequence
    from mptjax.runs.batch import track_sequences

    seq, cfg = load_sequence(mot15 / "TUD-Campus"), config.load(None, [])

    def rows():
        association.bind.cache_clear()           # a new process's programs
        found, _ = track_sequences([seq], cfg, progress=None)
        return found["TUD-Campus"]

    jax.config.update("jax_compilation_cache_dir", None)
    traced = rows()
    jax.config.update("jax_compilation_cache_dir", str(cache_on.parent / "xla"))
    kept = rows()                                                     # traces, keeps
    assert len(list(cache_on.glob("*.jaxexport"))) >= 2               # both device halves, each shape
    monkeypatch.setattr(exported.export, "export", lambda *a, **k: pytest.fail("traced again"))
    read_back = rows()
    np.testing.assert_array_equal(traced, kept)
    np.testing.assert_array_equal(traced, read_back)
    assert len(traced) > 100
