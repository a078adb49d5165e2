"""Sequences in groups, each group one batch of streams, run here or on a Ray cluster.

A group is tracked by one ``Tracker`` exactly as ``mptjax track`` would track it, so the
results do not depend on where a group runs. The driver reads the sequences and sends
them with the task (workers need mptjax installed, not the data), and writes all results
itself.
"""

import socket
from dataclasses import dataclass

from mptjax.errors import UserError
from mptjax.runs.batch import Timing, track_sequences


class ClusterError(UserError, RuntimeError):
    """Ray is missing or the cluster cannot be reached; the message says what to do."""


@dataclass(frozen=True)
class GroupResult:
    results: dict     # sequence name -> rows [N, 7]
    timing: Timing


def split_groups(sequences, group_size):
    """Consecutive groups of at most ``group_size`` sequences (all in one when None)."""
    if group_size is None:
        return [list(sequences)]
    if group_size < 1:
        raise ClusterError(f"--group-size must be >= 1, got {group_size}")
    return [list(sequences[i:i + group_size]) for i in range(0, len(sequences), group_size)]


def track_group(group, cfg):
    """Track one group as a batch (the unit of work, local or on a Ray worker)."""
    results, timing = track_sequences(group, cfg, progress=None)
    return GroupResult(results, timing)


def _merge(parts):
    results, timing = {}, Timing()
    for part in parts:
        results.update(part.results)
        timing = timing.merge(part.timing)
    return results, timing


def _check_reachable(address, timeout=5.0):
    """Fail fast for a HOST:PORT that nothing listens on (Ray itself retries for minutes)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as err:
        raise ClusterError(f"cannot connect to the Ray cluster at {address!r}: {err}") from None


def _connect(address):
    try:
        import ray
    except ImportError:
        raise ClusterError("--ray needs Ray: pip install 'mptjax[ray]'") from None
    if address != "local":
        _check_reachable(address)
    if not ray.is_initialized():
        try:
            if address == "local":
                ray.init(include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as err:
            hint = ""
            if "auth" in str(err).lower():  # Ray >= 2.61 authenticates every cluster by token
                hint = (" -- give this process the cluster's token: export RAY_AUTH_MODE=token "
                        "RAY_AUTH_TOKEN=<`ray get-auth-token` on the head node>")
            raise ClusterError(f"cannot connect to the Ray cluster at {address!r}: {err}{hint}") from None
    return ray


def track_groups(sequences, cfg, group_size=None, ray_address=None):
    """Track ``sequences`` in groups. Returns ({name: rows}, Timing) like ``track_sequences``.

    ray_address: None to run the groups here one after another; "local" to start a Ray
    instance on this machine; otherwise the address of a running cluster ("auto",
    "HOST:PORT" or "ray://HOST:PORT").
    """
    groups = split_groups(sequences, group_size)
    if ray_address is None:
        return _merge([track_group(g, cfg) for g in groups])
    ray = _connect(ray_address)
    remote = ray.remote(track_group)
    return _merge(ray.get([remote.remote(g, cfg) for g in groups]))
