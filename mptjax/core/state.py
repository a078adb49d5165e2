"""The padded track state that lives on the device, as a pytree.

Only what the jitted functions need is here: the motion model's moments and the per-track state
of the cost terms that keep one (``core.terms.TermState``: Deep SORT's gallery, the running
cues, OC-SORT's direction), each owned by its part. The life cycle (IDs, hits, misses,
confirmed or not) is host bookkeeping, see ``tracker.lifecycle``; the host hands the jitted
functions a validity mask [S, T] derived from it.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mptjax.core import terms as cost_terms
from mptjax.core.motion import MODELS
from mptjax.core.terms import StateSizes


@struct.dataclass
class TrackState:
    """Shapes: S streams, T track slots; the moments' trailing shapes are the motion model's
    (``core.kalman``'s: [8] and [3, 4]), each kept state's its term's (e.g. a gallery [S, T, B, F]).

    A term's state is here only while a term that keeps it is computed and its sizes give it
    something to keep (a gallery needs B and F > 0): motion-only trackers carry none, and the
    jitted functions neither take nor copy it.
    """

    mean: jnp.ndarray                 # [S, T, 8]    the motion model's mean (Kalman: box, velocities)
    cov: jnp.ndarray                  # [S, T, 3, 4] its covariance (Kalman: per axis, ``kalman``)
    terms: dict = struct.field(default_factory=dict)   # {Term.keeps: its state, [S, T, ...] leaves}
    motion: str = struct.field(pytree_node=False, default="constant_velocity")   # whose moments
    stateful: tuple = struct.field(pytree_node=False, default=())     # the terms whose state is kept
    sizes: StateSizes = struct.field(pytree_node=False, default=StateSizes())

    @property
    def shape(self) -> tuple[int, int]:
        """(S, T)."""
        return self.mean.shape[:2]


def empty_state(num_streams: int, capacity: int, sizes: StateSizes = StateSizes(),
                motion: str = "constant_velocity", terms: tuple[str, ...] = ()) -> "TrackState":
    """All slots free: their moments the motion model's free ones (``MotionModel.init``), the
    states the named ``terms`` keep (``Switches.stateful``) their ``TermState.init``'s."""
    s, t = num_streams, capacity
    mean, cov = MODELS[motion].init((s, t))
    kept = {key: state.init(s, t, sizes) for key, state in cost_terms.kept_states(terms).items()}
    return TrackState(mean=mean, cov=cov, terms={k: v for k, v in kept.items() if v is not None},
                      motion=motion, stateful=tuple(terms), sizes=sizes)


def grow(state: "TrackState", capacity: int) -> "TrackState":
    """Pad the track axis to ``capacity`` slots (new slots free)."""
    extra = capacity - state.shape[1]
    if extra <= 0:
        return state
    fresh = empty_state(state.shape[0], extra, state.sizes, state.motion, state.stateful)
    along_tracks = lambda old, new: jnp.concatenate([old, new], axis=1)   # noqa: E731
    return state.replace(**{f: jax.tree.map(along_tracks, getattr(state, f), getattr(fresh, f))
                            for f in ("mean", "cov", "terms")})
