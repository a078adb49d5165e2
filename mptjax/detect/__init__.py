"""Person detectors behind one interface (`detector.Detector`), and the registry by name.

  ssdlite   the TF Object Detection API's SSDLite-MobileNetV2 pedestrian model, imported
            once by `mptjax weights import-ssdlite` into the user cache
"""

from mptjax.detect.detector import (
    Detector,
    FrameDetections,
    ImageError,
    SSDLiteDetector,
)
from mptjax.detect.tiling import TiledDetector
from mptjax.detect.weights import WeightsError, load_weights

DETECTORS = ("ssdlite",)


def load_detector(name: str, tiles: tuple[int, int] | None = None, batch_size: int = 8) -> Detector:
    """A detector by name, its weights from the cache; `tiles` (rows, cols) adds tiling."""
    if name == "ssdlite":
        params, meta = load_weights("ssdlite")
        detector: Detector = SSDLiteDetector(params, meta, batch_size=batch_size)
    else:
        raise WeightsError(f"unknown detector {name!r}: choose from {', '.join(DETECTORS)}")
    if tiles is not None:
        detector = TiledDetector(detector, *tiles)
    return detector


__all__ = ["DETECTORS", "Detector", "FrameDetections", "ImageError", "SSDLiteDetector", "TiledDetector",
           "WeightsError", "load_detector", "load_weights"]
