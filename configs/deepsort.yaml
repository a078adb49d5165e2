# Deep SORT (Wojke et al. 2017): matching cascade on appearance gated by the Mahalanobis
# distance, then an IoU stage for tentative tracks. Appearance needs features appended to
# the detections (det.txt columns 11+, or Deep SORT's .npy files); without them the small
# motion weight decides alone (Deep SORT's lambda = 0 would leave ties).
detections:
  min_confidence: 0.3
  low_confidence: 0.0       # no BYTE stage (Deep SORT)
tracker:
  max_age: 30
  n_init: 3
  matching: cascade
  budget: 100
  output_boxes: filtered
  emit_tentative: false
  fill_gaps: 0
  reference_fps: 0          # life times in the sequence's frames, as Deep SORT counts them
association:
  gating_threshold: 9.4877
  weight_motion: 0.01
  weight_iou: 0.0
  weight_appearance: 1.0
  min_iou: 0.0              # no IoU gate in the cascade, as in Deep SORT
  max_appearance_distance: 0.2
  max_iou_distance: 0.7
