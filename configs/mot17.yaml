# MOT17-like scenes (30 fps, crowds, moving cameras) on det.txt input: the defaults with these
# changes, chosen on MOT17's first halves (train, frames 1 .. n//2+1) with experiments/mot17.py;
# docs/results.md, "MOT17". Camera motion comes from each sequence's gmc.txt (camera_motion.source:
# auto, the default). Not the defaults: PETS09-S2L1 (7 fps) and TUD want Deep SORT's cascade and
# a shorter life.
detections:
  low_confidence: 0.1      # BYTE: detections in [0.1, 0.75) only keep tracks (ByteTrack)
tracker:
  max_age: 90              # frames (3 s at 30 fps): people come back from behind others
  matching: global         # one Hungarian over all tracks, not Deep SORT's cascade by age
  output_boxes: detection  # the matched detection's box (better localised than the filtered one)
  fill_gaps: 30            # interpolate gaps of <= 30 missed frames (1 s) on re-detection
