"""Groups of sequences, run here and on a Ray instance that the test starts, give the
same results as one local batch."""

import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from mptjax.cli import main
from mptjax.runs.groups import ClusterError, split_groups

SEQS = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")


def results(out):
    return {p.name: p.read_bytes() for p in sorted(Path(out).glob("*.txt"))}


def test_split_groups():
    assert split_groups([1, 2, 3, 4, 5], 2) == [[1, 2], [3, 4], [5]]
    assert split_groups([1, 2, 3], None) == [[1, 2, 3]]
    with pytest.raises(ClusterError, match="--group-size must be >= 1"):
        split_groups([1], 0)


def test_groups_here_equal_one_batch(tmp_path, mot15):
    dirs = [str(mot15 / s) for s in SEQS]
    assert main(["track", *dirs, "--frames", "1-100", "--out", str(tmp_path / "one"),
                 "--quiet"]) == 0
    assert main(["batch", *dirs, "--frames", "1-100", "--group-size", "2",
                 "--out", str(tmp_path / "groups")]) == 0
    assert results(tmp_path / "one") == results(tmp_path / "groups")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ray_cluster_run_equals_local_run(tmp_path, mot15):
    ray_cli = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    port = _free_port()
    env_dir = tempfile.mkdtemp(prefix="ray")   # short: Ray's socket paths must fit 107 bytes
    # Ray >= 2.61 starts no cluster without a token; older ones ignore these variables. The
    # token is passed to every process by the environment, as the README's recipe says.
    token_env = dict(os.environ, RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(32))
    start = subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2",
                            "--include-dashboard=false", f"--temp-dir={env_dir}",
                            "--disable-usage-stats"], capture_output=True, text=True,
                           timeout=180, env=token_env)
    assert start.returncode == 0, start.stderr
    try:
        dirs = [str(mot15 / s) for s in SEQS]
        batch = [sys.executable, "-m", "mptjax.cli", "batch", *dirs, "--frames", "1-100",
                 "--group-size", "1", "--ray", f"127.0.0.1:{port}"]
        run = subprocess.run([*batch, "--out", str(tmp_path / "cluster")],
                             capture_output=True, text=True, timeout=600, env=token_env)
        assert run.returncode == 0, run.stderr
        assert main(["track", *dirs, "--frames", "1-100", "--out", str(tmp_path / "local"),
                     "--quiet"]) == 0
        assert results(tmp_path / "cluster") == results(tmp_path / "local")
        assert len(results(tmp_path / "local")) == 3
        # A driver with the wrong token is refused with one line that says what to set.
        wrong = dict(token_env, RAY_AUTH_TOKEN=secrets.token_hex(32))
        refused = subprocess.run([*batch, "--out", str(tmp_path / "refused")],
                                 capture_output=True, text=True, timeout=300, env=wrong)
        assert refused.returncode == 2, refused.stderr
        assert "export RAY_AUTH_MODE=token RAY_AUTH_TOKEN=" in refused.stderr.splitlines()[-1]
        assert "Traceback" not in refused.stderr
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
        shutil.rmtree(env_dir, ignore_errors=True)


def test_unreachable_cluster_is_a_clear_error(tmp_path, mot15):
    out = subprocess.run([sys.executable, "-m", "mptjax.cli", "batch", str(mot15 / "TUD-Campus"),
                          "--ray", f"127.0.0.1:{_free_port()}", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    assert "cannot connect to the Ray cluster" in out.stderr
