# Ablation: motion + re-ID features only.
appearance:
  reid_weights: builtin
association:
  weight_appearance: 1.0
  max_appearance_distance: 0.3
  iou_stage_appearance: true
