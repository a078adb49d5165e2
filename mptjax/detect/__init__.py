"""Person detectors behind one interface (`detector.Detector`), and the registry by name.

  ssdlite      the TF Object Detection API's SSDLite-MobileNetV2 pedestrian model, imported
               once by `mptjax weights import-ssdlite` into the user cache
  faster_rcnn  the chapter's Faster R-CNN + ResNet-30, trained by `mptjax train-detector`;
               the weights shipped in `mptjax/detect/trained/` by default
  yolox        Megvii's YOLOX (any size; COCO or ByteTrack's person models), imported once by
               `mptjax weights import-yolox FILE` into the user cache: the default
"""

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mptjax.detect.detector import (
    Detector,
    FasterRCNNDetector,
    FrameDetections,
    ImageError,
    SSDLiteDetector,
    YOLOXDetector,
)
from mptjax.detect.scene_scale import SceneScale
from mptjax.detect.tiling import TiledDetector
from mptjax.detect.weights import WeightsError, load_trained_weights, load_weights, load_weights_file

DEFAULT_DETECTOR = "yolox"
AUTO_SCALE = "auto"      # --input-scale auto: the scale chosen per scene (``scene_scale``)
# Trained on PETS09-S2L1 frames 1-300 (experiments/runs/frcnn_pets).
FASTER_RCNN_WEIGHTS = Path(__file__).parent / "trained" / "frcnn_pets09.msgpack"


EXPORTS = (".onnx", ".pth", ".pt", ".tar")    # models to import once, not weights to load


@dataclass(frozen=True)
class DetectorKind:
    """A detector of the registry: how to build it, and which ``--weights`` files it reads.

    build(weights, batch_size, score_threshold, input_scale, options) -> Detector, where weights
    is a path or None (its default), score_threshold None for its own default, and options the
    model options it takes (``takes_options``; others are refused before it is called).
    model: the "model" an imported weights file of it names in its .json (None: it takes no
    --weights file; "": any file without such a name, as trained weights are)."""

    build: Callable[..., Detector]
    model: str | None
    takes_options: bool = False


def _yolox(weights, batch_size, score_threshold, input_scale, options):
    params, meta = load_weights_file(Path(weights)) if weights is not None else load_weights("yolox")
    if meta.get("model") != "yolox":
        raise WeightsError(f"{weights}: not YOLOX weights (imported as {meta.get('model')!r})")
    return YOLOXDetector(params, meta, batch_size=batch_size,
                         score_threshold=0.01 if score_threshold is None else score_threshold,
                         input_scale=input_scale, **options)


def _ssdlite(weights, batch_size, score_threshold, input_scale, options):
    params, meta = load_weights("ssdlite")
    return SSDLiteDetector(params, meta, batch_size=batch_size)


def _faster_rcnn(weights, batch_size, score_threshold, input_scale, options):
    variables, meta = load_trained_weights(Path(weights or FASTER_RCNN_WEIGHTS))
    return FasterRCNNDetector(variables, meta, batch_size=batch_size,
                              score_threshold=0.7 if score_threshold is None else score_threshold)


# The detectors by name: a new one is a build function and one entry here.
REGISTRY = {
    "yolox": DetectorKind(_yolox, "yolox", takes_options=True),   # the default
    "ssdlite": DetectorKind(_ssdlite, None),
    "faster_rcnn": DetectorKind(_faster_rcnn, ""),                # the trained files of `train-detector`
}
DETECTORS = tuple(REGISTRY)


def check_weights_file(weights: str | Path) -> None:
    """A `--weights` file that exists and is loadable weights, not a model export to import
    first; WeightsError saying what to do otherwise."""
    path = Path(weights)
    if path.suffix.lower() in EXPORTS:
        raise WeightsError(f"--weights {path}: a model export, not imported weights: import it once with "
                           f"`mptjax weights import-yolox {path}` (then `--detector yolox` loads it)")
    if not path.is_file():
        raise WeightsError(f"--weights {path}: no such file")


def detector_for_weights(weights: str | Path | None) -> str:
    """The detector a `--weights` file is for: the one whose model its `.json` names, else the
    one that reads trained files; DEFAULT_DETECTOR without a file."""
    if weights is None:
        return DEFAULT_DETECTOR
    check_weights_file(weights)
    try:
        model = json.loads(Path(weights).with_suffix(".json").read_text()).get("model")
    except (OSError, ValueError, AttributeError):
        model = None
    named = [name for name, kind in REGISTRY.items() if kind.model and kind.model == model]
    return named[0] if named else next(name for name, kind in REGISTRY.items() if kind.model == "")


def load_detector(name: str, tiles: tuple[int, int] | None = None, batch_size: int = 8,
                  weights: str | Path | None = None, score_threshold: float | None = None,
                  input_scale: float | str = 1.0, **options) -> Detector:
    """A detector by name (``REGISTRY``); `tiles` (rows, cols) adds tiling.

    yolox reads `weights` (an imported `.msgpack`; default: the cache's `yolox`), scales frames
    by `input_scale` ("auto": chosen per scene, ``scene_scale.SceneScale``) and takes `options`
    (nms_iou, input_size, max_detections, classes);
    ssdlite reads its converted weights from the cache; faster_rcnn reads `weights` (default:
    the shipped PETS09 model). `score_threshold` defaults to 0.01 (yolox) and 0.7 (faster_rcnn,
    the chapter's).
    """
    kind = REGISTRY.get(name)
    if kind is None:
        raise WeightsError(f"unknown detector {name!r}: choose from {', '.join(DETECTORS)}")
    if weights is not None:
        check_weights_file(weights)
        if kind.model is None:
            readers = [n for n, k in REGISTRY.items() if k.model is not None]
            raise WeightsError(f"--weights is for {' and '.join(readers)}; {name}'s come from "
                               f"`mptjax weights import-{name}`")
    if input_scale == AUTO_SCALE and not kind.takes_options:
        input_scale = 1.0            # a detector of one input size: nothing to choose
    if not kind.takes_options and (options or input_scale != 1.0):
        given = [*options, *(["input_scale"] if input_scale != 1.0 else [])]
        takers = [n for n, k in REGISTRY.items() if k.takes_options]
        raise WeightsError(f"{', '.join(given)}: options of the {' and '.join(takers)} detector, not {name}")
    auto = input_scale == AUTO_SCALE
    detector = kind.build(weights, batch_size, score_threshold, 1.0 if auto else input_scale, options)
    if tiles is not None:
        detector = TiledDetector(detector, *tiles)
    return SceneScale(detector) if auto else detector     # outermost: it sees the frames' boxes


__all__ = ["AUTO_SCALE", "DEFAULT_DETECTOR", "DETECTORS", "REGISTRY", "Detector", "DetectorKind",
           "FasterRCNNDetector", "FrameDetections", "ImageError", "SSDLiteDetector", "SceneScale", "TiledDetector",
           "WeightsError", "YOLOXDetector",
           "detector_for_weights", "load_detector", "load_weights"]
