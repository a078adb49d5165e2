# SORT-like: IoU only, one Hungarian per frame, no Mahalanobis gate, tracks die after one
# missed frame (Bewley et al. 2016: max_age=1, min_hits=3, iou_threshold=0.3).
# Not a bit-exact SORT: SORT's filter state is (x, y, area, ratio) and it reports all
# tracks during the first min_hits frames; ours keeps Deep SORT's (cx, cy, a, h) filter.
detections:
  min_confidence: 0.0
  low_confidence: 0.0      # no BYTE stage (SORT)
tracker:
  max_age: 1
  n_init: 3
  matching: global
  output_boxes: filtered
  emit_tentative: false
  fill_gaps: 0
  reference_fps: 0         # max_age in the sequence's frames, as SORT counts it
association:
  gating_threshold: .inf   # no Mahalanobis gate
  weight_motion: 0.0
  weight_iou: 1.0
  min_iou: 0.3
  max_iou_distance: 0.7
  stale_cost: 0.0          # no soft cascade (SORT's tracks live one missed frame)
