# Detecting every n-th frame with our own detector: configs/video.yaml with one global assignment
# and a tighter motion gate. What `mptjax track VIDEO --detect-every N` uses for N > 1 without
# --config (mptjax.config.VIDEO_SPARSE_DEFAULTS; a test keeps them equal). Chosen on PETS09-S2L1
# frames 1-300 (docs/results.md, "Detecting every n-th frame: the default").
detections:               # the thresholds it was chosen with (no birth threshold)
  min_confidence: 0.7
  low_confidence: 0.2
tracker:
  output_boxes: detection
  matching: global     # not the cascade: after n frames of coasting, its head start swaps crossers
association:
  gating_threshold: 6.0
