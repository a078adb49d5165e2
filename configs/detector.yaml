# Faster R-CNN + ResNet-30 (the chapter's detector), trained from scratch with optax:
#   mptjax train-detector --config configs/detector.yaml --out experiments/runs/frcnn_pets
# PETS09-S2L1 frames 1-300 (gt bodies; heads and shoulders derived from them), body AP50
# scored on frames 301-397 at the end. Every key is the dataclass default spelled out.
seed: 0
model:
  depth: 30                  # ResNet depth: 18, 30, 34, 50, 101, 152
  width: 0.25                # channel multiplier (0.25: stages of 16, 32, 64, 128)
  input_size: [432, 576]     # (height, width) frames are resized to (PETS 576x768 x 0.75)
  anchor_scales: [12.0, 24.0, 48.0]   # sqrt(area), input px: 3 scales
  anchor_ratios: [1.0, 2.0, 3.0]      # height / width: 3 ratios -> 9 anchors per position
  rpn_channels: 128
  head_dim: 256
  roi_size: 7                # RoI Align output bins
  classes: [head, shoulder, body]
  pre_nms: 600
  post_nms: 100              # proposals at inference
  rpn_nms_iou: 0.7
  nms_iou: 0.5               # final per-class NMS
  max_per_class: 50
  min_score: 0.05            # NMS candidates; the detector then reports >= 0.7 by default
data:
  sequence: ../shared/data/mot15/PETS09-S2L1
  video: ../shared/data/video/PETS09-S2L1.avi
  frames: 1-300
  eval_frames: 301-397
  crowdhuman: ''             # CrowdHuman annotation_train.odgt (optional, added to the above)
  crowdhuman_images: ''      # its Images/ folder
  annotations: ''            # a CSV (image,x,y,w,h,class) or JSON of boxes (optional)
  images: ''                 # the folder those images are in
  max_boxes: 64              # boxes per image after deriving heads and shoulders
train:
  steps: 3000
  batch_size: 4
  learning_rate: 0.002       # AdamW, linear warm-up then cosine decay to 0
  warmup_steps: 200
  weight_decay: 0.0001
  clip_norm: 10.0
  rpn_batch: 256             # anchors sampled per image (IoU > 0.7 object, < 0.3 background)
  rpn_positive_fraction: 0.5
  rpn_positive_iou: 0.7
  rpn_negative_iou: 0.3
  train_proposals: 300
  roi_batch: 128
  roi_positive_fraction: 0.25
  box_loss_weight: 1.0       # lambda of the chapter's Eq. 4
  flip: true
  scale_jitter: 0.2
  colour_jitter: 0.2
  log_every: 20
  checkpoint_every: 100
