# Ablation: motion + the cbtf cue alone (best weight/gate on frames 1-300, experiments/appearance.py --tune).
association:
  cues:
    cbtf: {weight: 0.0, gate: 0.3}
