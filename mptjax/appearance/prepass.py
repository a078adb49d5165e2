"""The appearance pre-pass: what the config's association and linking need from the frames
(re-ID features, hand-made cues), computed per sequence before tracking."""

import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mptjax.core.association import Switches
from mptjax.io.sequence import SequenceError


@dataclass(frozen=True)
class AppearanceParams:
    """The config's ``appearance`` section: where appearance comes from when weighed.

    Re-ID features: from the detection files' extra columns (``reid_weights: ""``), or computed
    from the frames by the re-ID net (``builtin``: the weights shipped with mptjax, trained
    on PETS09-S2L1 frames 1-300; or a path to a ``reid.msgpack``). Hand-made cues are always
    computed from the frames, for the cues ``association.cues`` weighs or gates.
    """

    reid_weights: str = ""


def from_frames(cfg) -> bool:
    """Whether the config's association needs appearance computed from the frames (cues, or
    re-ID features by the net rather than from the detection files)."""
    switches = Switches.of(cfg.association)
    return bool(switches.cues) or (switches.reid and cfg.appearance.reid_weights != "")


class AppearanceInputs(NamedTuple):
    """What the tracker is fed beside the detections of a batch of sequences."""

    features: list | None   # per sequence, a row [F + C] per detection (re-ID, then cues), or None
    feature_dim: int        # F, the re-ID features' size (0: none)
    cue_dim: int            # C, the hand-made cues' size (0: none)

    def repeated(self, times: int) -> "AppearanceInputs":
        """The same for the sequences repeated ``times`` over (a batch of settings)."""
        return self._replace(features=None if self.features is None else self.features * times)


NO_APPEARANCE = AppearanceInputs(None, 0, 0)


def appearance_inputs(sequences, cfg, progress=None) -> AppearanceInputs:
    """Per sequence the feature rows [N, F + C] the config asks for (``AppearanceInputs``).

    Re-ID features come from the det files, or from the frames with ``appearance.reid_weights``;
    cues always from the frames. A config that needs frames a sequence lacks is an error.
    """
    from mptjax.appearance import describe
    from mptjax.core.cues import CUE_DIM

    switches = Switches.of(cfg.association)
    with_cues = bool(switches.cues)
    compute_reid = switches.reid and cfg.appearance.reid_weights != ""
    file_features = switches.reid and not compute_reid
    if file_features:
        missing = [s.name for s in sequences if s.detections.features is None]
        if missing:
            warnings.warn(f"association.weight_appearance > 0, but the detections of "
                          f"{', '.join(missing)} carry no features (and appearance.reid_weights is "
                          "empty): tracking without re-ID features", stacklevel=3)
            file_features = False
        dims = {s.detections.features.shape[1] for s in sequences} if file_features else set()
        if len(dims) > 1:
            raise SequenceError(f"sequences carry features of different sizes: {sorted(dims)}")
    if not (with_cues or compute_reid or file_features):
        return NO_APPEARANCE
    if from_frames(cfg):
        no_frames = [s.name for s in sequences if s.images is None]
        if no_frames:
            raise SequenceError(f"this config uses appearance from frames, but {', '.join(no_frames)} "
                                "has no img1/ folder: pass --video PATH")
    variables = describe.reid_variables(cfg.appearance.reid_weights) if compute_reid else None
    rows = []
    for s in sequences:
        d = s.detections
        parts = [d.features] if file_features else []
        if with_cues or compute_reid:
            wanted = (d.scores >= cfg.detections.lowest_kept) & (d.frames >= s.first_frame) \
                & (d.frames <= s.last_frame)
            parts.append(describe.describe_detections(s.images, d.frames, d.tlwh, wanted, s.first_frame,
                                                      s.last_frame, variables, with_cues, progress=progress))
        rows.append(np.concatenate(parts, axis=1).astype(np.float32))
    cue_dim = CUE_DIM if with_cues else 0
    return AppearanceInputs(rows, rows[0].shape[1] - cue_dim, cue_dim)


def fragment_appearance(seq, rows, reid_weights, ends=3):
    """{track id: (re-ID features of its last `ends` rows, of its first)} for linking, from the
    frames; None without re-ID weights or without frames."""
    if not reid_weights or seq.images is None or len(rows) == 0:
        return None
    from mptjax.appearance import describe

    picked, owners = [], []
    for tid in np.unique(rows[:, 1]):
        r = rows[rows[:, 1] == tid]
        r = r[np.argsort(r[:, 0], kind="stable")]
        for part, chosen in (("end", r[-ends:]), ("start", r[:ends])):
            picked.append(chosen)
            owners += [(int(tid), part)] * len(chosen)
    picked = np.concatenate(picked)
    feats = describe.describe_detections(seq.images, picked[:, 0].astype(int), picked[:, 2:6],
                                         np.ones(len(picked), bool), int(picked[:, 0].min()),
                                         int(picked[:, 0].max()), describe.reid_variables(reid_weights),
                                         with_cues=False)
    out = {}
    for (tid, part), f in zip(owners, feats, strict=True):
        end, start = out.setdefault(tid, ([], []))
        (end if part == "end" else start).append(f)   # the re-ID net already gives unit vectors
    return {tid: (np.asarray(e), np.asarray(st)) for tid, (e, st) in out.items()}
