"""The padded track state that lives on the device, as a pytree.

Only what the jitted functions need is here: filter moments, feature galleries, running cues
and the per-track state of the cost terms that keep one (``core.terms.TermState``). The
life cycle (IDs, hits, misses, confirmed or not) is host bookkeeping, see ``tracker.lifecycle``;
the host hands the jitted functions a validity mask [S, T] derived from it.
"""

import jax
import jax.numpy as jnp
from flax import struct
from jax import Array

from mptjax.core import terms as cost_terms
from mptjax.core.motion import MODELS


@struct.dataclass
class TrackState:
    """Shapes: S streams, T track slots, B gallery budget, F feature size, C cue size; the
    moments' trailing shapes are the motion model's (``core.kalman``'s: [8] and [3, 4]).

    Motion-only trackers (B or F zero) carry no gallery: its three fields are None, so the
    jitted functions neither take nor copy them; likewise `cues` without hand-made cues.
    """

    mean: jnp.ndarray                 # [S, T, 8]    the motion model's mean (Kalman: box, velocities)
    cov: jnp.ndarray                  # [S, T, 3, 4] its covariance (Kalman: per axis, ``kalman``)
    gallery: jnp.ndarray | None       # [S, T, B, F] last B appearance features (unit norm)
    gallery_len: jnp.ndarray | None   # [S, T] int32, features stored (<= B)
    gallery_pos: jnp.ndarray | None   # [S, T] int32, next ring-buffer slot to write
    cues: jnp.ndarray | None = None   # [S, T, C] running hand-made cues (``core.cues`` layout)
    terms: dict = struct.field(default_factory=dict)   # {term name: its state, [S, T, ...] leaves}
    motion: str = struct.field(pytree_node=False, default="constant_velocity")   # whose moments

    @property
    def has_gallery(self) -> bool:
        return self.gallery is not None

    @property
    def has_cues(self) -> bool:
        return self.cues is not None

    @property
    def shape(self) -> tuple[int, int]:
        """(S, T)."""
        return self.mean.shape[:2]

    @property
    def gallery_mask(self) -> Array:
        """[S, T, B] bool: which gallery rows hold a feature."""
        budget = self.gallery.shape[2]
        return jnp.arange(budget) < self.gallery_len[..., None]


def empty_state(num_streams: int, capacity: int, budget: int = 0, feature_dim: int = 0,
                cue_dim: int = 0, motion: str = "constant_velocity", terms: tuple[str, ...] = ()) -> "TrackState":
    """All slots free, their moments the motion model's free ones (``MotionModel.empty``) and
    the state of the named ``terms`` (``Switches.stateful``) their ``TermState.init``'s."""
    s, t = num_streams, capacity
    mean, cov = MODELS[motion].empty((s, t))
    state = TrackState(mean=mean, cov=cov, gallery=None, gallery_len=None, gallery_pos=None,
                       cues=jnp.zeros((s, t, cue_dim), jnp.float32) if cue_dim else None, motion=motion,
                       terms={name: cost_terms.BY_NAME[name].state.init(s, t) for name in terms})
    if budget == 0 or feature_dim == 0:
        return state
    return state.replace(gallery=jnp.zeros((s, t, budget, feature_dim), jnp.float32),
                         gallery_len=jnp.zeros((s, t), jnp.int32),
                         gallery_pos=jnp.zeros((s, t), jnp.int32))


def grow(state: "TrackState", capacity: int) -> "TrackState":
    """Pad the track axis to ``capacity`` slots (new slots free)."""
    extra = capacity - state.shape[1]
    if extra <= 0:
        return state
    budget, dim = state.gallery.shape[2:] if state.has_gallery else (0, 0)
    cue_dim = state.cues.shape[-1] if state.has_cues else 0
    fresh = empty_state(state.shape[0], extra, budget, dim, cue_dim, state.motion, tuple(state.terms))
    fields = ("mean", "cov", "terms") + (("gallery", "gallery_len", "gallery_pos")
                                         if state.has_gallery else ()) + (("cues",) if state.has_cues else ())
    along_tracks = lambda old, new: jnp.concatenate([old, new], axis=1)   # noqa: E731
    return state.replace(**{f: jax.tree.map(along_tracks, getattr(state, f), getattr(fresh, f)) for f in fields})
