"""The README's library example runs as written (on two simulated streams)."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_library_example_runs_and_tracks():
    text = README.read_text()
    section = text[text.index("## As a library"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope = {}
    exec(compile(code, str(README), "exec"), scope)
    rows = scope["rows"]
    assert len(rows) == 2 and all(r.shape == (20, 7) for r in rows)        # every frame of each stream
    for stream in rows:
        assert set(stream[:, 1].astype(int)) == {1}                       # one track, ID 1
        np.testing.assert_array_equal(np.sort(stream[:, 0]), np.arange(1, 21))


def test_the_package_exports_what_the_readme_uses_and_its_import_stays_light():
    """``import mptjax`` loads no JAX (the command line holds signals only around its own
    imports); each exported name resolves on first use; an unknown name is an AttributeError."""
    import subprocess
    import sys

    code = ("import sys, mptjax; assert 'jax' not in sys.modules, 'jax imported'; "
            "names = [n for n in mptjax.__all__ if n != '__version__']; "
            "assert all(getattr(mptjax, n) is not None for n in names); "
            "assert not hasattr(mptjax, 'no_such_name'); print(sorted(names))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['Tracker', 'config', 'prefilter', 'runs', 'track_source']"
