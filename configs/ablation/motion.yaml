# Ablation: motion only (= configs/default.yaml).
