# Detecting every n-th frame with our own detector: configs/video.yaml with a tighter motion gate
# and C-BIoU's buffered IoU. What `mptjax track VIDEO --detect-every N` uses for N > 1 without
# --config (mptjax.config.VIDEO_SPARSE_DEFAULTS; a test keeps them equal). Chosen at N = 3 on the
# peers harness's six PETS09-S2L1 views, frames 1-300, checked on 301-397 (docs/results.md,
# "Detecting every n-th frame: the default"; experiments/detect_every_views.py).
detections:               # the video defaults' score bands
  min_confidence: 0.6
  low_confidence: 0.2
  birth_confidence: 0.8
tracker:
  output_boxes: detection
association:
  gating_threshold: 6.0   # after n frames of coasting the filter's gate has grown: crossers swap
  iou_buffer: 0.2         # boxes grown by 0.2 x (w, h) a side: people move n times as far between detections
