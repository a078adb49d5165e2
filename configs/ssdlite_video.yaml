# Tracking SSDLite's detections (--detector ssdlite, usually with --tiles 2x2): score threshold
# and NMS chosen on PETS09-S2L1 frames 1-300 from the tiled detections (docs/results.md, "SSDLite
# from video"); the tracker is the default, writing the detector's boxes as the video defaults do.
detections:
  min_confidence: 0.5
  nms_iou: 0.5
tracker:
  output_boxes: detection
