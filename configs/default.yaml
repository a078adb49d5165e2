# mptjax default: motion only (Kalman + IoU), BYTE's low-score stage, one global assignment,
# life times as durations at 30 fps. Identical to the built-in defaults (mptjax.config.Config();
# a test keeps them equal). Chosen by a stated rule against the peer trackers on the same
# detections, checked leaving each case out (experiments/peers.py choose); see docs/results.md,
# "Against the peers on the same detections".
seed: 0
detections:
  min_confidence: 0.75     # public MOT15 detections start at 0.5; below 0.75 mostly clutter
  min_height: 0.0          # px
  nms_iou: 1.0             # 1.0: no extra NMS
  low_confidence: 0.1      # BYTE: also keep [this, min_confidence) for a last IoU stage (0: off)
  birth_confidence: 0.0    # only detections from this start tracks (BoT-SORT's; <= min_confidence: off;
                           # off here: det.txt scores come on any scale; the video defaults use 0.8)
tracker:
  max_age: 90              # frames at reference_fps (3 s) a confirmed track lives without a match
  n_init: 3                # consecutive hits to confirm
  matching: global         # one Hungarian over all tracks (or: cascade, Deep SORT's, by age)
  budget: 100              # appearance gallery size per track (when features are given)
  output_boxes: filtered   # write the Kalman-updated box (or: detection, the matched detection's)
  emit_tentative: true     # on confirmation, also write the 2 tentative frames
  fill_gaps: 30            # interpolate gaps of <= 30 missed frames at reference_fps (1 s)
  between_detections: interpolate  # --detect-every N: frames in between interpolated (or: predict)
  loop: host               # host: a device call a frame, matching on the host (the reference);
                           # device: whole chunks of frames in one jitted loop (same results)
  reference_fps: 30        # max_age, fill_gaps, linking.max_gap count frames at this rate and are
                           # scaled to each sequence's (7 fps: max_age 21); 0: the sequence's frames
association:
  motion: constant_velocity    # how tracks move (core.motion.MODELS): Deep SORT's Kalman filter on
                               # (x, y, a, h); constant_velocity_xywh: BoT-SORT's, on (x, y, w, h)
  kalman:
    std_weight_position: 0.05      # Deep SORT: 1/20 of the box height
    std_weight_velocity: 0.00625   # Deep SORT: 1/160 of the box height
    std_aspect: 0.01
    std_aspect_velocity: 1.0e-05
    std_aspect_measurement: 0.1
    min_height: 1.0                # px floor in the noise model (no singular covariances)
    jitter: 1.0e-06
    coast_size_change: 0.0         # > 0: a missed track's size velocity at most this part of its size a
                                   # frame (0: off; the video defaults 0.01: partial boxes, docs/results.md)
    max_size_change: 0.0           # > 0: a matched box whose height differs from the track's by more than
                                   # this part of it updates the position only, while the filter is sure
                                   # of the height (0: off; the video defaults 0.2, docs/results.md)
    jump_noise: 1.0                # >= 1: such a box, once taken, counts with this x its size axes' measurement
                                   # variance (1: as any other; the video defaults 16, docs/results.md)
  gating_threshold: 9.4877   # chi-square 95% quantile, 4 dof (the chapter uses 9)
  only_position: false
  weight_motion: 1.0         # cascade cost = motion * d^2/gate + iou * (1 - IoU)
  weight_iou: 1.0
  weight_appearance: 0.0
  weight_direction: 0.0      # OC-SORT's direction consistency: + weight * angle / pi (core/direction.py)
  min_iou: 0.05              # cascade gate: IoU with the predicted box > 0.05 (0: no gate)
  max_appearance_distance: 0.2
  max_iou_distance: 0.7      # IoU stage gate (Deep SORT)
  iou_buffer: 0.0            # IoUs of boxes grown by this x (w, h) on each side (C-BIoU; 0: plain IoU)
  iou_stage_appearance: false  # also apply max_appearance_distance in the IoU stage
  fuse_score: false          # BoT-SORT's score fusion: IoU costs are 1 - IoU x the detection's score
  byte_max_iou_distance: 0.5   # BYTE's low-score stage gate (ByteTrack: 0.5)
  unmatched_cost: 2.1        # first stage: a track and a detection left unmatched cost this together
                             # (ByteTrack's lapjv cost_limit); above the largest gated cost (1 + 0.95
                             # here), so it drops no pair itself; 0: the most pairs
  stale_cost: 0.5            # first stage: a track's pairs cost this x the part of its life (max_age)
                             # spent unmatched more: a soft cascade; 0: off
  cues:                      # hand-made cues (need frames); weight 0 and gate 0: unused
    rgb: {weight: 0.0, gate: 0.0}         # Bhattacharyya distance of RGB histograms
    hsv: {weight: 0.0, gate: 0.0}         # ... of HSV histograms
    cbtf: {weight: 0.0, gate: 0.0}        # RGB histograms after the brightness transfer
    colour: {weight: 0.0, gate: 0.0}      # dominant colour and its nearest named colour
    area: {weight: 0.0, gate: 0.0}        # |log area ratio| to the track's running area
    neighbours: {weight: 0.0, gate: 0.0}  # distances to the nearest people, in box heights
    momentum: 0.8            # running cues follow detections at 1 - momentum
linking:                   # offline tracklet linking after tracking (off: see docs/guide.md, "Configs")
  enabled: false
  max_gap: 30                # frames between a fragment's end and the next one's start
  max_distance: 0.5          # constant-velocity extrapolation error, in box heights
  max_scale: 0.3             # |log(height ratio)| at most
  fill: true                 # interpolate the frames between linked fragments
  weight_appearance: 1.0     # + re-ID distance of the fragment ends (with appearance.reid_weights)
  max_appearance_distance: 0.3
appearance:
  reid_weights: ''           # '': re-ID features from det files; builtin; or a reid.msgpack
camera_motion:             # moving cameras: tracks moved by the camera's motion before each prediction
  source: auto               # auto: gmc.txt where a sequence has one, else estimated from the frames of
                             # videos and image folders, else none; or: file, frames, none
  width: 320                 # px: frames downscaled to this width to estimate the motion
  max_corners: 150           # corners followed per frame (sparse optical flow + RANSAC similarity)
  min_inliers: 12            # fewer RANSAC inliers: the identity for that frame (counted in summary.json)
  ransac_threshold: 1.0      # px, at the downscaled width
  still_frames: 10           # that many estimates in a row moving no frame corner by still_px find the
                             # camera still (0: never, every frame estimated; docs/guide.md, "Moving cameras")
  still_px: 1.0              # px at full size: above the estimate's noise on a still camera (p99 0.5-0.8)
  still_check: 5             # a still camera: every 5th frame estimated, the rest the identity, until it moves
