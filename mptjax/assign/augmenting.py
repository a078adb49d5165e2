"""An exact assignment solver in JAX, all streams at once: successive shortest augmenting
paths (the Hungarian method in its Dijkstra form), one jittable while loop per stream, vmapped.

It solves what the reference (``assign.hungarian``, scipy) solves on a gated matrix: among
the matchings of feasible pairs (cost < ``INFEASIBLE``, candidate row and column) one with
the most pairs and, among those, the least total cost -- or, with a price for leaving a row
and a column unmatched, the least cost counting it; and Deep SORT's cascade, the rows in
groups by level (lowest first), each group matched on the columns the earlier ones left.

Why it is exact: each augmentation takes a shortest augmenting path under reduced costs
(the potentials keep every residual edge's reduced cost >= 0), so after k augmentations the
matching has the least cost of all with k pairs; it stops when no augmenting path is left,
i.e. at the largest cardinality (Berge). The k-th path's true cost (its reduced length plus
the free column's potential) never decreases with k, so with a price the search stops at the
first path that would cost the price or more. Only feasible pairs are edges, so costs stay small
and float32 is enough; the cost of a matching can differ from the reference's in the last
float32 digits, and where two matchings tie the two solvers may pick different ones.
Costs must be finite where feasible; negative costs are allowed.
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core.costs import INFEASIBLE

_NO_LEVEL = jnp.iinfo(jnp.int32).max


class _Matching(NamedTuple):
    """One problem's matching and potentials: T rows (tracks), D columns (detections)."""

    col4row: Array     # [T] int32: matched column, -1
    row4col: Array     # [D] int32: matched row, -1
    pi_row: Array      # [T] potentials (0 for unmatched rows)
    pi_col: Array      # [D]
    grew: Array        # [] bool: the last search found an augmenting path


class _Search(NamedTuple):
    """A shortest-path search from every unmatched row of the group at once."""

    dist_row: Array    # [T] distance (inf: not reached)
    dist_col: Array    # [D] tentative distance
    pred: Array        # [D] int32: the row the column's shortest path comes from
    done: Array        # [D] bool: the column's distance is final (or it is not in the graph)
    sink: Array        # [] int32: the free column reached, -1 while searching
    delta: Array       # [] its distance (inf: no augmenting path)


def _forced(edge):
    """[S, T, D] edges -> the pairs every solution takes: the row's only edge and the
    column's only one (in the cascade too: no other row wants the column). [S, T, D] bool."""
    return edge & (edge.sum(axis=2, keepdims=True) == 1) & (edge.sum(axis=1, keepdims=True) == 1)


def _settle(cost, m, group, avail, s):
    """Settle the nearest unsettled column: a free one ends the search, a matched one
    reaches its row, whose edges to the unsettled columns are relaxed."""
    tentative = jnp.where(s.done, jnp.inf, s.dist_col)
    j = jnp.argmin(tentative).astype(jnp.int32)
    delta = tentative[j]
    i = m.row4col[j]
    row = jnp.maximum(i, 0)
    reached = (i >= 0) & jnp.isfinite(delta)
    done = s.done.at[j].set(True)
    through = delta + jnp.where(avail, cost[row] + m.pi_row[row] - m.pi_col, jnp.inf)
    better = reached & ~done & (through < s.dist_col)
    return _Search(jnp.where(reached, s.dist_row.at[row].set(delta), s.dist_row),
                   jnp.where(better, through, s.dist_col), jnp.where(better, row, s.pred), done,
                   jnp.where((i < 0) & jnp.isfinite(delta), j, -1), delta)


def _augment(cost, price, group, avail, m):
    """One shortest augmenting path from the group's unmatched rows, if any and if it costs
    less than ``price`` (inf: any): search, then update the potentials (+= min(distance,
    delta): reduced costs stay >= 0) and flip the path's edges."""
    sources = group & (m.col4row < 0)
    reduced = jnp.where(sources[:, None] & avail[None, :], cost + m.pi_row[:, None] - m.pi_col, jnp.inf)
    first = _Search(jnp.where(sources, 0.0, jnp.inf), jnp.min(reduced, axis=0),
                    jnp.argmin(reduced, axis=0).astype(jnp.int32), ~avail, jnp.int32(-1), jnp.float32(0))
    s = jax.lax.while_loop(lambda s: (s.sink < 0) & jnp.isfinite(s.delta),
                           lambda s: _settle(cost, m, group, avail, s), first)
    # The path's true cost: its reduced length, less its row's potential (0: unmatched), plus
    # its free column's.
    grew = (s.sink >= 0) & (s.delta + m.pi_col[jnp.maximum(s.sink, 0)] < price)
    pi_row = jnp.where(grew & group, m.pi_row + jnp.minimum(s.dist_row, s.delta), m.pi_row)
    pi_col = jnp.where(grew & avail, m.pi_col + jnp.minimum(s.dist_col, s.delta), m.pi_col)

    def flip(state):
        col4row, row4col, j = state
        i = s.pred[j]
        return col4row.at[i].set(j), row4col.at[j].set(i), col4row[i]

    col4row, row4col, _ = jax.lax.while_loop(lambda state: state[2] >= 0, flip,
                                             (m.col4row, m.row4col, jnp.where(grew, s.sink, -1)))
    return _Matching(col4row, row4col, pi_row, pi_col, grew)


def _match_group(cost, price, avail, floor, rows, levels, level, m):
    """Match the rows of one level on the columns still free, from fresh potentials: rows 0,
    columns ``floor`` (<= every cost) -- one value for all, since a search stops at the
    nearest free column, which is the nearest in true cost while the free columns'
    potentials are equal."""
    group = rows & (levels == level) & (m.col4row < 0)
    avail = avail & (m.row4col < 0)
    m = m._replace(pi_row=jnp.zeros_like(m.pi_row), pi_col=jnp.full_like(m.pi_col, floor),
                   grew=jnp.any(group))
    return jax.lax.while_loop(lambda m: m.grew, lambda m: _augment(cost, price, group, avail, m), m)


def _solve_one(cost, levels, price):
    """One problem: cost [T, D] (inf: no edge), levels [T], price [] (inf: none) -> matched
    column [T] (-1)."""
    rows, avail = jnp.any(jnp.isfinite(cost), axis=1), jnp.any(jnp.isfinite(cost), axis=0)
    lowest = jnp.min(cost)
    floor = jnp.minimum(0.0, jnp.where(jnp.isfinite(lowest), lowest, 0.0))
    num_rows, num_cols = cost.shape
    m = _Matching(jnp.full(num_rows, -1, jnp.int32), jnp.full(num_cols, -1, jnp.int32),
                  jnp.zeros(num_rows), jnp.zeros(num_cols), jnp.asarray(False))

    def next_level(level):
        return jnp.min(jnp.where(rows & (levels > level), levels, _NO_LEVEL))

    def group(state):
        level, m = state
        return next_level(level), _match_group(cost, price, avail, floor, rows, levels, level, m)

    start = next_level(jnp.iinfo(jnp.int32).min)
    return jax.lax.while_loop(lambda state: state[0] < _NO_LEVEL, group, (start, m))[1].col4row


# A batch whose streams' contested parts (what the forced pairs leave) all fit in one of these
# sizes (rows and columns) is solved as [size, size] problems, the smallest that fits:
# nearly always one does, and the solver's steps then cost a fraction of the padded [T, D] ones.
COMPACT_SIZES = (4, 8, 16)


def _members(mask, size):
    """[S, N] bool -> ([S, size] the indices of the True entries in order, padded with 0;
    [S, size] bool: real)."""
    rank = jnp.cumsum(mask, axis=1) - 1
    streams = jnp.arange(mask.shape[0])[:, None]
    index = jnp.zeros((mask.shape[0], size), jnp.int32).at[streams, jnp.where(mask, rank, size)].set(
        jnp.arange(mask.shape[1], dtype=jnp.int32)[None, :], mode="drop")
    return index, jnp.arange(size) < mask.sum(axis=1, keepdims=True)


def _solve_compact(cost, levels, price, size):
    """The contested parts (cost [S, T, D], inf: no edge), each moved to the front of a
    [size, size] problem, solved, and moved back: [S, T] matched column (-1)."""
    row, real_row = _members(jnp.any(jnp.isfinite(cost), axis=2), size)
    col, real_col = _members(jnp.any(jnp.isfinite(cost), axis=1), size)
    sub = jnp.take_along_axis(jnp.take_along_axis(cost, row[:, :, None], axis=1), col[:, None, :], axis=2)
    sub = jnp.where(real_row[:, :, None] & real_col[:, None, :], sub, jnp.inf)
    picked = jax.vmap(_solve_one)(sub, jnp.take_along_axis(levels, row, axis=1), price)
    matched_col = jnp.where(picked >= 0, jnp.take_along_axis(col, jnp.maximum(picked, 0), axis=1), -1)
    streams = jnp.arange(cost.shape[0])[:, None]
    return jnp.full(cost.shape[:2], -1, jnp.int32).at[streams, jnp.where(real_row, row, cost.shape[1])].set(
        matched_col, mode="drop")


def _contested(cost, rows, cols, price=None):
    """-> (forced pairs [S, T, D], the contested edges left [S, T, D]), both bool; a pair at
    ``price`` [S] or more is no edge."""
    edge = cost < INFEASIBLE
    if price is not None:
        edge &= cost < price[:, None, None]
    if rows is not None:
        edge &= jnp.asarray(rows, bool)[:, :, None]
    if cols is not None:
        edge &= jnp.asarray(cols, bool)[:, None, :]
    forced = _forced(edge)
    # Forced pairs are components of their own: matched at once, out of the search.
    return forced, edge & ~jnp.any(forced, axis=2)[:, :, None] & ~jnp.any(forced, axis=1)[:, None, :]


def contested_size(cost: ArrayLike, rows: ArrayLike | None = None, cols: ArrayLike | None = None) -> Array:
    """The most rows or columns any stream's contested part has: [] int (what decides the
    problem size ``solve_streams`` solves at)."""
    return _largest(_contested(jnp.asarray(cost), rows, cols)[1])


def _largest(edge):
    """[S, T, D] edges -> the most rows or columns with an edge in any stream, []."""
    return jnp.maximum(jnp.max(jnp.sum(jnp.any(edge, axis=2), axis=1)),
                       jnp.max(jnp.sum(jnp.any(edge, axis=1), axis=1)))


def solve_streams(cost: ArrayLike, rows: ArrayLike | None = None, cols: ArrayLike | None = None,
                  levels: ArrayLike | None = None, price: ArrayLike | None = None) -> Array:
    """Gated assignment (or, with levels, the matching cascade) of every stream, jittable.

    cost [S, T, D]; rows [S, T], cols [S, D]: candidate tracks and detections (bool; None:
    all); levels [S, T] ints: the cascade's levels (frames since update; None: one
    Hungarian); price [S]: what leaving a track and a detection unmatched costs (inf, or
    None: no price). Returns matched [S, T] int32: each track's detection, or -1 -- the same
    contract as ``assign.batched.solve_streams``.

    Forced pairs (``_forced``) are matched at once; the rest, the contested part, is solved
    compacted to the smallest of ``COMPACT_SIZES`` that every stream's fits, else at full size.
    """
    cost = jnp.asarray(cost)
    num_streams, num_rows, num_cols = cost.shape
    levels = jnp.zeros((num_streams, num_rows), jnp.int32) if levels is None else jnp.asarray(levels, jnp.int32)
    price = jnp.full(num_streams, jnp.inf) if price is None else jnp.asarray(price, jnp.float32)
    forced, edge = _contested(cost, rows, cols, price)
    contested = jnp.where(edge, cost.astype(jnp.float32), jnp.inf)
    matched = jnp.where(jnp.any(forced, axis=2), jnp.argmax(forced, axis=2), -1).astype(jnp.int32)
    needed = _largest(edge)
    sizes = [n for n in COMPACT_SIZES if n < max(num_rows, num_cols)]
    # The smallest size that fits (the last choice: the full [T, D] problem).
    choice = sum((needed > n).astype(jnp.int32) for n in sizes)
    branches = [partial(_solve_compact, size=n) for n in sizes] + [jax.vmap(_solve_one)]
    rest = jax.lax.switch(choice, branches, contested, levels, price)
    return jnp.maximum(matched, rest)
