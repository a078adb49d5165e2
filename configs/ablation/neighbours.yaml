# Ablation: motion + the neighbours cue alone (best weight/gate on frames 1-300, experiments/appearance.py --tune).
association:
  cues:
    neighbours: {weight: 0.5, gate: 0.0}
