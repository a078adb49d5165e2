# Tracking what our own detectors find (mptjax track VIDEO, or --detector): what a run with a
# detector and no --config uses (mptjax.config.VIDEO_DEFAULTS; a test keeps them equal).
# YOLOX-Nano's score threshold chosen on PETS09-S2L1 frames 1-300 (README "From video to
# trajectories"); everything else is the default tracker.
detections:
  min_confidence: 0.6
