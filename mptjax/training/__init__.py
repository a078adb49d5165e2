"""Training the chapter's networks: the shared loop (``loop``: `TrainState`, the resumable
loop, schedules), the detector's (``detector``, its data in ``detection_data``, its anchor
and RoI targets in ``anchor_targets``) and the re-ID net's (``reid``, its crops in
``reid_data``). Training imports the models; no inference code imports training.
"""
