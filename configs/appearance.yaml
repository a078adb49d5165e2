# Full appearance: re-ID features (the shipped weights) + all hand-made cues, computed from
# the frames (img1/ or --video). Chosen on PETS09-S2L1 frames 1-300 only, with
# `python3 experiments/appearance.py --tune` and the probes in docs/results.md, "Appearance ablation".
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
  max_appearance_distance: 0.3   # cosine distance gate (re-ID trained with box jitter)
  iou_stage_appearance: true     # the gate also guards the IoU stage (1-frame gaps, tentatives)
  unmatched_cost: 0.0            # the most pairs, as chosen (the default's price is set for the
                                 # motion + IoU cost; re-ID and cues raise the costs above it)
  stale_cost: 0.0                # no soft cascade: the cascade itself, as chosen
  cues:
    rgb: {weight: 0.2, gate: 0.0}
    hsv: {weight: 0.2, gate: 0.0}
    cbtf: {weight: 0.2, gate: 0.0}
    colour: {weight: 0.2, gate: 0.0}
    area: {weight: 1.0, gate: 0.5}       # |log area ratio| <= 0.5
    neighbours: {weight: 0.5, gate: 0.0}
linking:
  enabled: true                  # offline linking of fragments (motion, gap, re-ID of the ends):
                                 # on frames 1-300 ID switches 17 -> 15, IDF1 61.15 -> 62.20
