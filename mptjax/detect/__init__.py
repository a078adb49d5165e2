"""Person detectors behind one interface (`detector.Detector`), and the registry by name.

  ssdlite      the TF Object Detection API's SSDLite-MobileNetV2 pedestrian model, imported
               once by `mptjax weights import-ssdlite` into the user cache
  faster_rcnn  the chapter's Faster R-CNN + ResNet-30, trained by `mptjax train-detector`;
               the weights shipped in `mptjax/detect/trained/` by default
  yolox        Megvii's YOLOX (any size; COCO or ByteTrack's person models), imported once by
               `mptjax weights import-yolox FILE` into the user cache: the default
"""

import json
from pathlib import Path

from mptjax.detect.detector import (
    Detector,
    FasterRCNNDetector,
    FrameDetections,
    ImageError,
    SSDLiteDetector,
    YOLOXDetector,
)
from mptjax.detect.tiling import TiledDetector
from mptjax.detect.weights import WeightsError, load_trained_weights, load_weights, load_weights_file

DETECTORS = ("yolox", "ssdlite", "faster_rcnn")
DEFAULT_DETECTOR = "yolox"
# Trained on PETS09-S2L1 frames 1-300 (experiments/runs/frcnn_pets).
FASTER_RCNN_WEIGHTS = Path(__file__).parent / "trained" / "frcnn_pets09.msgpack"


EXPORTS = (".onnx", ".pth", ".pt", ".tar")    # models to import once, not weights to load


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
    """The detector a `--weights` file is for: yolox for an imported model (its `.json` says
    so), faster_rcnn for a trained one; DEFAULT_DETECTOR without a file."""
    if weights is None:
        return DEFAULT_DETECTOR
    check_weights_file(weights)
    meta = Path(weights).with_suffix(".json")
    try:
        return "yolox" if json.loads(meta.read_text()).get("model") == "yolox" else "faster_rcnn"
    except (OSError, ValueError, AttributeError):
        return "faster_rcnn"


def load_detector(name: str, tiles: tuple[int, int] | None = None, batch_size: int = 8,
                  weights: str | Path | None = None, score_threshold: float | None = None,
                  input_scale: float = 1.0, **options) -> Detector:
    """A detector by name; `tiles` (rows, cols) adds tiling.

    yolox reads `weights` (an imported `.msgpack`; default: the cache's `yolox`), scales frames
    by `input_scale` and takes `options` (nms_iou, input_size, max_detections, classes);
    ssdlite reads its converted weights from the cache; faster_rcnn reads `weights` (default:
    the shipped PETS09 model). `score_threshold` defaults to 0.01 (yolox) and 0.7 (faster_rcnn,
    the chapter's).
    """
    if weights is not None:
        check_weights_file(weights)
    if name != "yolox" and (options or input_scale != 1.0):
        given = [*options, *(["input_scale"] if input_scale != 1.0 else [])]
        raise WeightsError(f"{', '.join(given)}: options of the yolox detector, not {name}")
    if name == "yolox":
        params, meta = load_weights_file(Path(weights)) if weights is not None else load_weights("yolox")
        if meta.get("model") != "yolox":
            raise WeightsError(f"{weights}: not YOLOX weights (imported as {meta.get('model')!r})")
        detector: Detector = YOLOXDetector(params, meta, batch_size=batch_size,
                                           score_threshold=0.01 if score_threshold is None else score_threshold,
                                           input_scale=input_scale, **options)
    elif name == "ssdlite":
        if weights is not None:
            raise WeightsError("--weights is for yolox and faster_rcnn; "
                               "ssdlite's come from `mptjax weights import-ssdlite`")
        params, meta = load_weights("ssdlite")
        detector = SSDLiteDetector(params, meta, batch_size=batch_size)
    elif name == "faster_rcnn":
        variables, meta = load_trained_weights(Path(weights or FASTER_RCNN_WEIGHTS))
        detector = FasterRCNNDetector(variables, meta, batch_size=batch_size,
                                      score_threshold=0.7 if score_threshold is None else score_threshold)
    else:
        raise WeightsError(f"unknown detector {name!r}: choose from {', '.join(DETECTORS)}")
    if tiles is not None:
        detector = TiledDetector(detector, *tiles)
    return detector


__all__ = ["DEFAULT_DETECTOR", "DETECTORS", "Detector", "FasterRCNNDetector", "FrameDetections", "ImageError",
           "SSDLiteDetector", "TiledDetector", "WeightsError", "YOLOXDetector", "detector_for_weights",
           "load_detector", "load_weights"]
