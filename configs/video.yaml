# Tracking what our own detectors find (mptjax track VIDEO, or --detector): what a run with a
# detector and no --config uses (mptjax.config.VIDEO_DEFAULTS; a test keeps them equal).
# Chosen on PETS09-S2L1 frames 1-300 with YOLOX-Nano (docs/results.md, "The video defaults, chosen on PETS09-S2L1 1-300"):
# detections from 0.7 start and keep tracks; those in [0.2, 0.7) only keep them (BYTE).
detections:
  min_confidence: 0.7
  low_confidence: 0.2
