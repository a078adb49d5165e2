# Ablation: motion + the hsv cue alone (best weight/gate on frames 1-300, experiments/appearance.py --tune).
association:
  cues:
    hsv: {weight: 0.0, gate: 0.3}
