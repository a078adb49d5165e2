"""The README's library example runs as written (on two simulated streams)."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_library_example_runs_and_tracks():
    text = README.read_text()
    section = text[text.index("## As a library"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    # Two people walking right, one per stream, seen in every frame with a high score.
    frames = [[np.array([[10.0 + 3 * k + 50 * s, 20.0, 30.0, 80.0, 0.95]]) for s in range(2)]
              for k in range(20)]
    scope = {"frames": frames}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["rows_a"].shape[1] == scope["rows_b"].shape[1] == 7 and len(scope["rest"]) == 2
    last = np.concatenate([scope["rows_a"], scope["rest"][0]])   # the last two frames' rows
    assert len(last) == 2 and set(last[:, 1].astype(int)) == {1}  # one track, ID 1
