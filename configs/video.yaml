# Tracking straight from video with our own detector (mptjax track VIDEO, or a sequence folder
# with --detector): SSDLite on the whole frame plus 2x2 tiles. Score threshold and NMS chosen
# on PETS09-S2L1 frames 1-300 (README "From video to trajectories"); the tracker is the default.
detections:
  min_confidence: 0.5
  nms_iou: 0.5
