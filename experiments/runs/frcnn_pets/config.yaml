seed: 0
model:
  depth: 30
  width: 0.25
  input_size:
  - 432
  - 576
  anchor_scales:
  - 12.0
  - 24.0
  - 48.0
  anchor_ratios:
  - 1.0
  - 2.0
  - 3.0
  rpn_channels: 128
  head_dim: 256
  roi_size: 7
  classes:
  - head
  - shoulder
  - body
  pre_nms: 600
  post_nms: 100
  rpn_nms_iou: 0.7
  nms_iou: 0.5
  max_per_class: 50
  min_score: 0.05
data:
  sequence: ../shared/data/mot15/PETS09-S2L1
  video: ../shared/data/video/PETS09-S2L1.avi
  frames: 1-300
  eval_frames: 301-397
  crowdhuman: ''
  crowdhuman_images: ''
  annotations: ''
  images: ''
  max_boxes: 64
train:
  steps: 3000
  batch_size: 4
  learning_rate: 0.002
  warmup_steps: 200
  weight_decay: 0.0001
  clip_norm: 10.0
  rpn_batch: 256
  rpn_positive_fraction: 0.5
  rpn_positive_iou: 0.7
  rpn_negative_iou: 0.3
  train_proposals: 300
  roi_batch: 128
  roi_positive_fraction: 0.25
  box_loss_weight: 1.0
  flip: true
  scale_jitter: 0.2
  colour_jitter: 0.2
  log_every: 20
  checkpoint_every: 100
