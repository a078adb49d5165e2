# Tracking what our own detector finds, with appearance: the video thresholds it was chosen with plus
# configs/appearance.yaml (re-ID with the shipped weights, the hand-made cues, offline linking).
# Keeps identities through crossings best when detecting every n-th frame (docs/results.md,
# "YOLOX detecting every n-th frame"), at the re-ID net's cost: ~20 ms a detection on a 2-core
# CPU, more than the skipped frames save (`--config configs/video_appearance.yaml`).
detections:               # the video thresholds it was chosen with (before 2026-12-23)
  min_confidence: 0.7
  low_confidence: 0.2
appearance:
  reid_weights: builtin
tracker:                         # the life cycle these settings were chosen with (the defaults
  matching: cascade              # before 2026-12-23): Deep SORT's cascade, Kalman-filtered
  output_boxes: filtered         # boxes, 30 frames of life and gaps of 8, counted in the
  max_age: 30                    # sequence's own frames
  fill_gaps: 8
  reference_fps: 0
association:
  weight_appearance: 1.0
  max_appearance_distance: 0.3
  iou_stage_appearance: true
  unmatched_cost: 0.0            # the most pairs, as chosen (the default's price is set for the
                                 # motion + IoU cost; re-ID and cues raise the costs above it)
  stale_cost: 0.0                # no soft cascade: the cascade itself, as chosen
  cues:
    rgb: {weight: 0.2, gate: 0.0}
    hsv: {weight: 0.2, gate: 0.0}
    cbtf: {weight: 0.2, gate: 0.0}
    colour: {weight: 0.2, gate: 0.0}
    area: {weight: 1.0, gate: 0.5}
    neighbours: {weight: 0.5, gate: 0.0}
linking:
  enabled: true
