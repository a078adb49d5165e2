# Ablation: motion + the colour cue alone (best weight/gate on frames 1-300, experiments/appearance.py --tune).
association:
  cues:
    colour: {weight: 0.5, gate: 0.0}
