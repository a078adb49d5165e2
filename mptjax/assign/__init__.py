"""Assignment of tracks to detections on the host: the reference solver and the batched one."""

from mptjax.assign.batched import solve_streams
from mptjax.assign.hungarian import matching_cascade, min_cost_matching

__all__ = ["matching_cascade", "min_cost_matching", "solve_streams"]
