# Tracking SSDLite's detections (--detector ssdlite, usually with --tiles 2x2): score threshold
# and NMS chosen on PETS09-S2L1 frames 1-300 from the tiled detections (docs/results.md, "SSDLite
# from video"); the tracker is the default.
detections:
  min_confidence: 0.5
  birth_confidence: 0.0     # measured without a birth threshold
  nms_iou: 0.5
