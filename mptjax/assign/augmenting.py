"""An exact assignment solver in JAX, all streams at once: successive shortest augmenting
paths (the Hungarian method in its Dijkstra form), one jittable while loop per stream, vmapped.

It solves what the reference (``assign.hungarian``, scipy) solves on a gated matrix: among
the matchings of feasible pairs (cost < ``INFEASIBLE``, candidate row and column) one with
the most pairs and, among those, the least total cost; and Deep SORT's cascade, the rows in
groups by level (lowest first), each group matched on the columns the earlier ones left.

Why it is exact: each augmentation takes a shortest augmenting path under reduced costs
(the potentials keep every residual edge's reduced cost >= 0), so after k augmentations the
matching has the least cost of all with k pairs; it stops when no augmenting path is left,
i.e. at the largest cardinality (Berge). Only feasible pairs are edges, so costs stay small
and float32 is enough; the cost of a matching can differ from the reference's in the last
float32 digits, and where two matchings tie the two solvers may pick different ones.
Costs must be finite where feasible; negative costs are allowed.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core.costs import INFEASIBLE

# The solver's modes: what the next iteration of its loop does.
NEXT_GROUP, START, SEARCH, AUGMENT, DONE = range(5)
_NO_LEVEL = jnp.iinfo(jnp.int32).max


class _Search(NamedTuple):
    """One problem's solver state: T rows (tracks), D columns (detections)."""

    mode: Array        # [] int32, one of the modes above
    level: Array       # [] int32: the current group's level
    group: Array       # [T] bool: rows of the current group
    avail: Array       # [D] bool: columns the current group may take
    col4row: Array     # [T] int32: matched column, -1
    row4col: Array     # [D] int32: matched row, -1
    pi_row: Array      # [T] potentials (0 for unmatched rows)
    pi_col: Array      # [D]
    dist_row: Array    # [T] shortest distance found (inf: not reached)
    dist_col: Array    # [D] tentative distance
    pred: Array        # [D] int32: the row the column's shortest path comes from
    done: Array        # [D] bool: the column's distance is final (or it is not in the graph)
    cursor: Array      # [] int32: the column the augmentation is at


def _reduced(cost, s, i):
    """Reduced costs [D] of row i's edges: cost + pi(row) - pi(col) (inf: no edge)."""
    return cost[i] + s.pi_row[i] - s.pi_col


def _next_group(cost, edge, rows, levels, s):
    """Start the group of the lowest level above the current one, or finish."""
    level = jnp.min(jnp.where(rows & (levels > s.level), levels, _NO_LEVEL))
    group = rows & (levels == level)
    avail = jnp.any(edge, axis=0) & (s.row4col < 0)       # columns no earlier group took
    # Potentials for a fresh problem: rows 0, columns all at most the cheapest edge. One value
    # for all columns: a search stops at the nearest free column, which is the nearest in
    # true cost only while the free columns' potentials are equal (each search adds the
    # same amount to all of them).
    lowest = jnp.min(jnp.where(group[:, None] & avail[None, :], cost, jnp.inf))
    return s._replace(mode=jnp.where(level == _NO_LEVEL, DONE, START), level=level, group=group,
                      avail=avail, pi_row=jnp.zeros_like(s.pi_row),
                      pi_col=jnp.full_like(s.pi_col, jnp.minimum(0.0, jnp.where(jnp.isfinite(lowest), lowest, 0.0))))


def _start(cost, s):
    """A new search from every unmatched row of the group at once (a super source)."""
    sources = s.group & (s.col4row < 0)
    reduced = jnp.where(sources[:, None] & s.avail[None, :], cost + s.pi_row[:, None] - s.pi_col, jnp.inf)
    dist = jnp.min(reduced, axis=0)
    found = jnp.any(jnp.isfinite(dist))
    return s._replace(mode=jnp.where(found, SEARCH, NEXT_GROUP),
                      dist_row=jnp.where(sources, 0.0, jnp.inf), dist_col=dist,
                      pred=jnp.argmin(reduced, axis=0).astype(jnp.int32), done=~s.avail)


def _search(cost, s):
    """Settle the nearest column: a free one ends the search (potentials updated), a matched
    one reaches its row, whose edges are relaxed."""
    tentative = jnp.where(s.done, jnp.inf, s.dist_col)
    j = jnp.argmin(tentative).astype(jnp.int32)
    delta = tentative[j]
    done = s.done.at[j].set(True)
    i = s.row4col[j]
    sink = i < 0
    # Found: potentials += min(distance, delta) keeps every reduced cost >= 0.
    pi_row = jnp.where(sink & s.group, s.pi_row + jnp.minimum(s.dist_row, delta), s.pi_row)
    pi_col = jnp.where(sink & s.avail, s.pi_col + jnp.minimum(s.dist_col, delta), s.pi_col)
    # Reached a matched row: relax its edges to the columns not settled.
    row = jnp.maximum(i, 0)
    through = delta + jnp.where(s.avail, _reduced(cost, s, row), jnp.inf)
    better = ~sink & ~done & (through < s.dist_col)
    return s._replace(
        mode=jnp.where(jnp.isfinite(delta), jnp.where(sink, AUGMENT, SEARCH), NEXT_GROUP),
        pi_row=pi_row, pi_col=pi_col, done=done, cursor=j,
        dist_row=jnp.where(sink, s.dist_row, s.dist_row.at[row].set(delta)),
        dist_col=jnp.where(better, through, s.dist_col), pred=jnp.where(better, row, s.pred))


def _augment(s):
    """Flip one edge of the path back from the free column found; at its source row, start
    the next search."""
    j = s.cursor
    i = s.pred[j]
    before = s.col4row[i]
    return s._replace(mode=jnp.where(before < 0, START, AUGMENT), cursor=before,
                      row4col=s.row4col.at[j].set(i), col4row=s.col4row.at[i].set(j))


def _solve_one(cost, rows, cols, levels):
    """One stream: cost [T, D], rows [T], cols [D], levels [T] -> matched column [T] (-1)."""
    edge = (cost < INFEASIBLE) & rows[:, None] & cols[None, :]
    cost = jnp.where(edge, cost.astype(jnp.float32), jnp.inf)
    num_rows, num_cols = cost.shape
    rows = rows & jnp.any(edge, axis=1)
    start = _Search(mode=jnp.int32(NEXT_GROUP), level=jnp.int32(jnp.iinfo(jnp.int32).min),
                    group=jnp.zeros(num_rows, bool), avail=jnp.zeros(num_cols, bool),
                    col4row=jnp.full(num_rows, -1, jnp.int32), row4col=jnp.full(num_cols, -1, jnp.int32),
                    pi_row=jnp.zeros(num_rows), pi_col=jnp.zeros(num_cols),
                    dist_row=jnp.zeros(num_rows), dist_col=jnp.zeros(num_cols),
                    pred=jnp.zeros(num_cols, jnp.int32), done=jnp.ones(num_cols, bool),
                    cursor=jnp.int32(0))

    def body(s):
        branches = (lambda s: _next_group(cost, edge, rows, levels, s), lambda s: _start(cost, s),
                    lambda s: _search(cost, s), _augment, lambda s: s)
        return jax.lax.switch(s.mode, branches, s)

    return jax.lax.while_loop(lambda s: s.mode != DONE, body, start).col4row


def solve_streams(cost: ArrayLike, rows: ArrayLike | None = None, cols: ArrayLike | None = None,
                  levels: ArrayLike | None = None) -> Array:
    """Gated assignment (or, with levels, the matching cascade) of every stream, jittable.

    cost [S, T, D]; rows [S, T], cols [S, D]: candidate tracks and detections (bool; None:
    all); levels [S, T] ints: the cascade's levels (frames since update; None: one
    Hungarian). Returns matched [S, T] int32: each track's detection, or -1 -- the same
    contract as ``assign.batched.solve_streams``.
    """
    cost = jnp.asarray(cost)
    num_streams, num_rows, num_cols = cost.shape
    rows = jnp.ones((num_streams, num_rows), bool) if rows is None else jnp.asarray(rows, bool)
    cols = jnp.ones((num_streams, num_cols), bool) if cols is None else jnp.asarray(cols, bool)
    levels = jnp.zeros((num_streams, num_rows), jnp.int32) if levels is None else jnp.asarray(levels, jnp.int32)
    return jax.vmap(_solve_one)(cost, rows, cols, levels)
