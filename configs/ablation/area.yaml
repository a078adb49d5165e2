# Ablation: motion + the area cue alone (best weight/gate on frames 1-300, experiments/appearance.py --tune).
association:
  cues:
    area: {weight: 1.0, gate: 0.5}
