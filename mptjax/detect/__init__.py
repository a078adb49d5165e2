"""Person detectors behind one interface (`detector.Detector`), and the registry by name.

  ssdlite      the TF Object Detection API's SSDLite-MobileNetV2 pedestrian model, imported
               once by `mptjax weights import-ssdlite` into the user cache
  faster_rcnn  the chapter's Faster R-CNN + ResNet-30, trained by `mptjax train-detector`;
               the weights shipped in `mptjax/detect/trained/` by default
"""

from pathlib import Path

from mptjax.detect.detector import (
    Detector,
    FasterRCNNDetector,
    FrameDetections,
    ImageError,
    SSDLiteDetector,
)
from mptjax.detect.tiling import TiledDetector
from mptjax.detect.weights import WeightsError, load_trained_weights, load_weights

DETECTORS = ("ssdlite", "faster_rcnn")
# Trained on PETS09-S2L1 frames 1-300 (experiments/runs/frcnn_pets).
FASTER_RCNN_WEIGHTS = Path(__file__).parent / "trained" / "frcnn_pets09.msgpack"


def load_detector(name: str, tiles: tuple[int, int] | None = None, batch_size: int = 8,
                  weights: str | Path | None = None, score_threshold: float | None = None) -> Detector:
    """A detector by name; `tiles` (rows, cols) adds tiling.

    ssdlite reads its converted weights from the cache; faster_rcnn reads `weights` (default:
    the shipped PETS09 model) and reports detections scoring >= `score_threshold` (default 0.7).
    """
    if name == "ssdlite":
        if weights is not None:
            raise WeightsError("--weights is for faster_rcnn; ssdlite's come from `mptjax weights import-ssdlite`")
        params, meta = load_weights("ssdlite")
        detector: Detector = SSDLiteDetector(params, meta, batch_size=batch_size)
    elif name == "faster_rcnn":
        variables, meta = load_trained_weights(Path(weights or FASTER_RCNN_WEIGHTS))
        detector = FasterRCNNDetector(variables, meta, batch_size=batch_size,
                                      score_threshold=0.7 if score_threshold is None else score_threshold)
    else:
        raise WeightsError(f"unknown detector {name!r}: choose from {', '.join(DETECTORS)}")
    if tiles is not None:
        detector = TiledDetector(detector, *tiles)
    return detector


__all__ = ["DETECTORS", "Detector", "FasterRCNNDetector", "FrameDetections", "ImageError", "SSDLiteDetector", "TiledDetector",
           "WeightsError", "load_detector", "load_weights"]
