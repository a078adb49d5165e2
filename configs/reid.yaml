# Re-ID training (mptjax train-reid --config configs/reid.yaml --out DIR).
# Identity crops from the shared PETS09-S2L1 gt, frames 1-300; evaluated on 301-397
# (queries from 301-349, gallery from 350-397).
seed: 0
data:
  sequence: ../shared/data/mot15/PETS09-S2L1
  video: ../shared/data/video/PETS09-S2L1.avi
  frames: 1-300
  eval_frames: 301-397
  market: ''             # or a Market-1501-style folder of <pid>_c<cam>*.jpg crops
  tracklets: ''          # or, self-supervised, a results file of ours on this sequence
  min_track_length: 10
  min_height: 20.0
  copies: 3              # each gt box plus 2 jittered copies (detector-like boxes)
  box_jitter: 0.15
train:
  loss: cosine_softmax
  steps: 400
  identities_per_batch: 8
  crops_per_identity: 4
  learning_rate: 0.001
  warmup_steps: 50
  weight_decay: 0.0001
  triplet_margin: 0.3
  log_every: 20
  checkpoint_every: 50
