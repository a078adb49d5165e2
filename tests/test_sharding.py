"""The stream axis sharded over several (here: simulated CPU) devices gives the same results.

JAX fixes its device count when it starts, so the sharded run happens in a subprocess with
XLA_FLAGS=--xla_force_host_platform_device_count=4.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mptjax.tracker import Tracker

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, {tests!r})
    from test_tracker import run_streams, scene
    from mptjax.tracker import Tracker
    assert jax.device_count() == 4, jax.devices()
    tracker = Tracker(num_streams=8, devices=jax.devices())
    rows = run_streams(tracker, [scene(s, n=30) for s in range(8)])
    print(json.dumps({{"sharding": str(tracker.state.mean.sharding),
                      "rows": [r.tolist() for r in rows]}}))
""")


@pytest.mark.slow
def test_sharded_equals_unsharded():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    tests = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", SCRIPT.format(tests=tests)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert "streams" in result["sharding"]

    from test_tracker import run_streams, scene

    rows = run_streams(Tracker(num_streams=8), [scene(s, n=30) for s in range(8)])
    for got, want in zip(result["rows"], rows):
        np.testing.assert_array_equal(np.asarray(got).reshape(-1, 7), want)


def test_stream_count_must_divide_over_devices():
    import jax

    with pytest.raises(ValueError, match="multiple of the number of devices"):
        Tracker(num_streams=3, devices=[jax.devices()[0]] * 2)
