"""The chapter's hand-made appearance cues, as jitted functions over batches.

Per detection, `describe` packs the cues into one vector `[C]` (layout in `CUE_SLICES`):

  rgb         RGB histograms, 3 x 16 bins, each channel summing to 1
  hsv         HSV histograms, 3 x 16 bins (the CBTF maps V, brightness, between them)
  dominant    the dominant colour (RGB in [0, 1]) of the torso region
  area        box area, px^2 (the track keeps a running value)
  neighbours  distances to the 3 nearest other people, in own box heights (groups)

and the `*_cost` functions compare a track's running cues `[..., T, C]` with detections'
`[..., D, C]`, giving `[..., T, D]` cost terms for the association (0 = same).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

BINS = 16
NEIGHBOURS = 3
FAR = 5.0  # box heights: neighbour distances are clipped here; missing neighbours count as far
CUE_SLICES = {
    "rgb": slice(0, 3 * BINS),
    "hsv": slice(3 * BINS, 6 * BINS),
    "dominant": slice(6 * BINS, 6 * BINS + 3),
    "area": slice(6 * BINS + 3, 6 * BINS + 4),
    "neighbours": slice(6 * BINS + 4, 6 * BINS + 4 + NEIGHBOURS),
}
CUE_DIM = 6 * BINS + 4 + NEIGHBOURS

# Basic colour terms (Berlin & Kay's eleven), as sRGB in [0, 1].
NAMED_COLOURS = {
    "black": (0.0, 0.0, 0.0), "white": (1.0, 1.0, 1.0), "grey": (0.5, 0.5, 0.5),
    "red": (0.8, 0.1, 0.1), "orange": (1.0, 0.55, 0.0), "yellow": (0.95, 0.9, 0.1),
    "green": (0.1, 0.6, 0.2), "blue": (0.1, 0.25, 0.8), "purple": (0.5, 0.15, 0.6),
    "pink": (1.0, 0.6, 0.75), "brown": (0.45, 0.3, 0.15),
}
_PALETTE = np.asarray(list(NAMED_COLOURS.values()), np.float32)


def rgb_to_hsv(rgb: ArrayLike) -> Array:
    """[..., 3] in [0, 1] -> [..., 3] (hue, saturation, value) in [0, 1]."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    value = jnp.max(rgb, axis=-1)
    spread = value - jnp.min(rgb, axis=-1)
    safe = jnp.where(spread > 0, spread, 1.0)
    hue = jnp.where(value == r, (g - b) / safe, jnp.where(value == g, 2.0 + (b - r) / safe, 4.0 + (r - g) / safe))
    hue = jnp.where(spread > 0, (hue / 6.0) % 1.0, 0.0)
    saturation = jnp.where(value > 0, spread / jnp.where(value > 0, value, 1.0), 0.0)
    return jnp.stack([hue, saturation, value], axis=-1)


def channel_histograms(pixels: ArrayLike, bins: int = BINS) -> Array:
    """[N, P, 3] values in [0, 1] -> [N, 3, bins], each channel's histogram summing to 1."""
    index = jnp.clip((pixels * bins).astype(jnp.int32), 0, bins - 1)
    counts = jax.nn.one_hot(index, bins).sum(axis=1)  # [N, 3, bins]
    return counts / jnp.maximum(counts.sum(-1, keepdims=True), 1.0)


def dominant_colour(pixels: ArrayLike, levels: int = 4) -> Array:
    """[N, P, 3] -> [N, 3]: centre of the most populated cell of a levels^3 RGB grid."""
    q = jnp.clip((pixels * levels).astype(jnp.int32), 0, levels - 1)
    cell = (q[..., 0] * levels + q[..., 1]) * levels + q[..., 2]
    best = jnp.argmax(jax.nn.one_hot(cell, levels**3).sum(axis=1), axis=-1)
    rgb = jnp.stack([best // (levels * levels), (best // levels) % levels, best % levels], axis=-1)
    return (rgb + 0.5) / levels


def nearest_named_colour(rgb: ArrayLike) -> Array:
    """[..., 3] -> [...] int index into NAMED_COLOURS."""
    return jnp.argmin(jnp.sum((rgb[..., None, :] - _PALETTE) ** 2, axis=-1), axis=-1)


def neighbour_pattern(tlwh: ArrayLike, mask: ArrayLike) -> Array:
    """tlwh [D, 4], mask [D] -> [D, NEIGHBOURS]: sorted centre distances to the nearest other
    valid boxes, in units of the box's own height, clipped at FAR (also for missing ones)."""
    centre = tlwh[:, :2] + tlwh[:, 2:] / 2
    dist = jnp.linalg.norm(centre[:, None] - centre[None], axis=-1) / jnp.maximum(tlwh[:, 3:4], 1.0)
    others = mask[None, :] & ~jnp.eye(len(tlwh), dtype=bool)
    dist = jnp.where(others, jnp.minimum(dist, FAR), FAR)
    nearest = jnp.sort(dist, axis=1)[:, :NEIGHBOURS]
    return jnp.pad(nearest, ((0, 0), (0, max(0, NEIGHBOURS - nearest.shape[1]))), constant_values=FAR)


@jax.jit
def describe(crops: ArrayLike, tlwh: ArrayLike, mask: ArrayLike) -> Array:
    """crops [D, h, w, 3] RGB in [0, 1], tlwh [D, 4] px, mask [D] -> cue vectors [D, CUE_DIM]."""
    n, h, w, _ = crops.shape
    pixels = crops.reshape(n, -1, 3)
    # The torso (rows 20-60 %, middle half of the width) carries the clothing colour;
    # the crop's edges are mostly background.
    torso = crops[:, int(0.2 * h) : int(0.6 * h), w // 4 : 3 * w // 4].reshape(n, -1, 3)
    return jnp.concatenate([
        channel_histograms(pixels).reshape(n, -1),
        channel_histograms(rgb_to_hsv(pixels)).reshape(n, -1),
        dominant_colour(torso),
        (tlwh[:, 2] * tlwh[:, 3])[:, None],
        neighbour_pattern(tlwh, mask),
    ], axis=1)


def bhattacharyya(p: ArrayLike, q: ArrayLike) -> Array:
    """Histograms [..., K, B] (rows sum to 1) -> Bhattacharyya distance [...] in [0, 1],
    the mean over the K channels of sqrt(1 - sum sqrt(p q))."""
    coefficient = jnp.sum(jnp.sqrt(jnp.maximum(p * q, 0.0)), axis=-1)
    return jnp.mean(jnp.sqrt(jnp.maximum(1.0 - coefficient, 0.0)), axis=-1)


def cbtf(source_v: ArrayLike, target_v: ArrayLike) -> Array:
    """Cumulative brightness transfer function from two V histograms [B] -> f at the B + 1
    bin edges [B + 1]: f(b) = C_target^-1(C_source(b)) (Prosser et al.), a monotone map.

    Outside the source's brightness range f continues as a pure gain (f(b) = b * f(b0) / b0
    below, likewise above), which is what a lighting change does to the darker or brighter
    channels that V (the brightest channel) does not cover.
    """
    bins = source_v.shape[-1]
    edges = jnp.linspace(0.0, 1.0, bins + 1)
    source_c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(source_v)])
    target_c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(target_v)])
    f = jnp.interp(source_c, target_c, edges)      # for target_c flat runs, interp takes the first
    lo = jnp.argmax(source_c > 1e-6) - 1           # last edge before the source's mass starts
    hi = jnp.argmax(source_c >= 1.0 - 1e-6)        # first edge after it ends
    gain_lo = f[lo + 1] / jnp.maximum(edges[lo + 1], 1e-6)
    gain_hi = f[hi] / jnp.maximum(edges[hi], 1e-6)
    f = jnp.where(jnp.arange(bins + 1) <= lo, edges * gain_lo, f)
    f = jnp.where(jnp.arange(bins + 1) > hi, edges * gain_hi, f)
    return jnp.clip(f, 0.0, 1.0)


def rebin(hist: ArrayLike, f: ArrayLike) -> Array:
    """Histogram [B] over [0, 1] pushed through a monotone map given at the B + 1 bin edges:
    each bin's mass spreads uniformly over [f(left), f(right)] -> [B]."""
    bins = hist.shape[-1]
    edges = jnp.linspace(0.0, 1.0, bins + 1)
    a, b = f[:-1, None], f[1:, None]                          # [B, 1] mapped source bins
    overlap = jnp.maximum(jnp.minimum(b, edges[None, 1:]) - jnp.maximum(a, edges[None, :-1]), 0.0)
    width = b - a
    point = jax.nn.one_hot(jnp.clip((a[:, 0] * bins).astype(jnp.int32), 0, bins - 1), bins)
    share = jnp.where(width > 1e-9, overlap / jnp.maximum(width, 1e-9), point)  # [B, B]
    return hist @ share


def _pairs(track, det, part):
    """[..., T, C], [..., D, C] -> the cue `part` of each, broadcast to [..., T, D, ...]."""
    return track[..., :, None, CUE_SLICES[part]], det[..., None, :, CUE_SLICES[part]]


def histogram_cost(track: ArrayLike, det: ArrayLike, part: slice) -> Array:
    """Bhattacharyya distance of the `rgb` or `hsv` histograms -> [..., T, D]."""
    t, d = _pairs(track, det, part)
    shape = t.shape[:-1] + (3, BINS)
    return bhattacharyya(t.reshape(shape), d.reshape(d.shape[:-1] + (3, BINS)))


def cbtf_cost(track: ArrayLike, det: ArrayLike) -> Array:
    """RGB histograms compared after pushing the detection's through the CBTF that maps its
    brightness (V) distribution onto the track's -> [..., T, D]. A lighting change scales
    all channels alike, so the transfer undoes it while colour differences remain."""
    t_rgb, d_rgb = _pairs(track, det, "rgb")
    t_hsv, d_hsv = _pairs(track, det, "hsv")
    shape = jnp.broadcast_shapes(t_rgb.shape, d_rgb.shape)[:-1]
    t_rgb = jnp.broadcast_to(t_rgb, shape + (3 * BINS,)).reshape(-1, 3, BINS)
    d_rgb = jnp.broadcast_to(d_rgb, shape + (3 * BINS,)).reshape(-1, 3, BINS)
    t_v = jnp.broadcast_to(t_hsv, shape + (3 * BINS,)).reshape(-1, 3, BINS)[:, 2]
    d_v = jnp.broadcast_to(d_hsv, shape + (3 * BINS,)).reshape(-1, 3, BINS)[:, 2]
    f = jax.vmap(cbtf)(d_v, t_v)                                              # [P, B + 1]
    mapped = jax.vmap(lambda h, g: jax.vmap(rebin, in_axes=(0, None))(h, g))(d_rgb, f)
    return bhattacharyya(t_rgb, mapped).reshape(shape)


def colour_cost(track: ArrayLike, det: ArrayLike) -> Array:
    """Half for a different nearest named colour of the dominant colours, half their RGB
    distance (scaled to [0, 1]) -> [..., T, D]."""
    t, d = _pairs(track, det, "dominant")
    named = (nearest_named_colour(t) != nearest_named_colour(d)).astype(jnp.float32)
    return 0.5 * named + 0.5 * jnp.linalg.norm(t - d, axis=-1) / jnp.sqrt(3.0)


def area_cost(track: ArrayLike, det: ArrayLike) -> Array:
    """|log(detection area / track's running area)| -> [..., T, D]."""
    t, d = _pairs(track, det, "area")
    return jnp.abs(jnp.log(jnp.maximum(d[..., 0], 1.0) / jnp.maximum(t[..., 0], 1.0)))


def neighbour_cost(track: ArrayLike, det: ArrayLike) -> Array:
    """Mean difference of the neighbour-distance patterns, in box heights -> [..., T, D]."""
    t, d = _pairs(track, det, "neighbours")
    return jnp.mean(jnp.abs(t - d), axis=-1)


COSTS = {
    "rgb": lambda track, det: histogram_cost(track, det, "rgb"),
    "hsv": lambda track, det: histogram_cost(track, det, "hsv"),
    "cbtf": cbtf_cost,
    "colour": colour_cost,
    "area": area_cost,
    "neighbours": neighbour_cost,
}
COST_NAMES = tuple(COSTS)


def cue_costs(track: ArrayLike, det: ArrayLike, names: tuple[str, ...] = COST_NAMES) -> dict:
    """The named cues' cost terms: {name: [..., T, D]}."""
    return {name: COSTS[name](track, det) for name in names}


def init_running(num_streams: int, capacity: int, sizes) -> Array | None:
    """The running cues [S, T, C] of free slots (``sizes.cue_dim``, ``terms.StateSizes``); None
    for C = 0 (the cue terms are then skipped)."""
    return jnp.zeros((num_streams, capacity, sizes.cue_dim), jnp.float32) if sizes.cue_dim else None


def update_running(running: ArrayLike, seen, p) -> Array:
    """Matched slots' running cues follow their detection's (``seen.cues``, ``core.terms.Seen``)
    at 1 - ``p.cues.momentum``; a started slot takes its detection's."""
    m = p.cues.momentum
    followed = jnp.where(seen.matched[..., None], m * running + (1 - m) * seen.cues, running)
    return jnp.where(seen.started[..., None], seen.cues, followed)
