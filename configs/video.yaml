# Tracking what our own detectors find (mptjax track VIDEO, or --detector): what a run with a
# detector and no --config uses (mptjax.config.VIDEO_DEFAULTS; a test keeps them equal).
# Detections from 0.6 keep tracks in the main stages, only those from 0.8 start one (BoT-SORT's
# new-track threshold), those in [0.2, 0.6) keep tracks in BYTE's last stage. Chosen against the
# peers on the video cases of experiments/peers.py (docs/results.md, "Against the peers").
detections:
  min_confidence: 0.6
  low_confidence: 0.2
  birth_confidence: 0.8
tracker:
  output_boxes: detection  # YOLOX's boxes are tight: the matched detection's box
association:
  kalman:
    coast_size_change: 0.01  # a missed track keeps at most 1% of its size a frame as size velocity: a
                             # person going behind another gives a fast-shrinking partial box first
                             # (docs/results.md, "Eighth round")
    max_size_change: 0.2     # a matched box 20% taller or shorter than the track updates its position only,
                             # while the filter is sure of the height: a box around two people, or a
                             # partial one (docs/results.md, "Ninth round")
    jump_noise: 16.0         # such a box, once the filter is unsure enough to take it, counts as one of 4x
                             # the size sd: the person's own box still passes the gate next frame
                             # (docs/results.md, "Tenth round")
