"""`mptjax report --html`: the page's figures from hand-made metrics (what each shows, the best
setting marked, nothing fetched from anywhere), then a real sweep's page in headless Chromium."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from mptjax.cli import main
from mptjax.eval.hota import ALPHAS
from mptjax.view.report import ReportRun, grid_axes, page


def _metrics(hota, sequences=("A", "B")):
    one = {"HOTA": hota, "DetA": hota, "AssA": hota, "MOTA": hota - 0.1, "IDF1": hota + 0.1, "IDSW": 3,
           "Frag": 4, "FP": 5, "FN": 6, **{f"{c}_alpha": list(np.linspace(hota + 0.2, 0.0, len(ALPHAS)))
                                         for c in ("HOTA", "DetA", "AssA")}}
    return {**{s: dict(one) for s in sequences}, "COMBINED": one}


def _runs(grid):
    """A run per combination of grid {key: values}, HOTA rising along every axis."""
    import itertools

    keys, runs = list(grid), []
    for k, combo in enumerate(itertools.product(*grid.values())):
        hota = 0.3 + 0.01 * sum(grid[key].index(v) * (i + 1) for i, (key, v) in enumerate(zip(keys, combo)))
        runs.append(ReportRun(Path(f"/runs/{k:03d}"), _metrics(hota), {"A": (1, 50), "B": (1, 70)}, 100.0,
                              tuple(f"{key}={v}" for key, v in zip(keys, combo))))
    return runs


def test_the_page_shows_every_run_and_marks_the_best_setting():
    runs = _runs({"tracker.max_age": ["5", "15", "30"], "tracker.n_init": ["1", "3"]})
    text = page(runs)
    assert text.count("<tr") == len(runs) + 1 and text.count('<tr class="best">') == 1
    assert "&#9733; tracker.max_age=30 tracker.n_init=3" in text          # the best, starred
    assert text.count('class="bar"') == len(runs) * 3 * 3                  # runs x (A, B, COMBINED) x 3
    assert text.count('class="curve"') == len(runs) * 3                    # HOTA, DetA, AssA
    cells = re.findall(r'<rect class="(cell|best)"', text)
    assert len(cells) == 6 and cells.count("best") == 1                    # a 3 x 2 heat map
    assert "mptjax rerun /runs/005 --out OUT" in text
    assert "frames scored: A 1-50, B 1-70" in text
    # one file that fetches nothing: no script, stylesheet link, image or frame
    assert not re.search(r"<script|<link|<img|<iframe|src=|url\(", text)


def test_one_axis_is_a_line_and_three_are_small_multiples():
    line = page(_runs({"tracker.max_age": ["5", "15", "30"]}))
    assert 'class="sweep-line"' in line and line.count('<circle class="best"') == 1
    assert line.count('<circle class="setting"') == 2
    three = page(_runs({"a.x": ["1", "2"], "a.y": ["1", "2"], "a.z": ["1", "2", "3"]}))
    assert three.count('class="heatmap"') == 3 and three.count('<rect class="best"') == 1
    assert grid_axes(_runs({"a.x": ["1", "2"]})[:1]) == {}                  # one setting: no grid


def test_runs_outside_a_sweep_get_no_grid_figure():
    runs = [ReportRun(Path(f"/runs/{name}"), _metrics(h), {"A": (1, 9)}, 50.0) for name, h in (("x", .4), ("y", .5))]
    text = page(runs)
    assert 'id="sweep"' not in text and "&#9733; /runs/y" in text


@pytest.mark.slow
def test_a_sweeps_page_renders_in_chromium(tmp_path, mot15, capsys):
    from playwright.sync_api import sync_playwright

    out = tmp_path / "sweep"
    assert main(["sweep", str(mot15 / "TUD-Campus"), "--frames", "1-40", "--grid", "tracker.max_age=5,30",
                 "--grid", "tracker.n_init=1,3", "--out", str(out)]) == 0
    html_path = tmp_path / "report.html"
    assert main(["report", *map(str, sorted(out.glob("0*"))), "--html", str(html_path)]) == 0
    assert "report page: 4 runs" in capsys.readouterr().err
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=["--no-sandbox", "--disable-gpu"])
        view = browser.new_page(viewport={"width": 1200, "height": 900})
        view.goto(html_path.as_uri())
        boxes = [view.locator("svg").nth(k).bounding_box() for k in range(view.locator("svg").count())]
        assert len(boxes) == 3 and all(b["width"] > 200 and b["height"] > 100 for b in boxes)  # bars, alpha, grid
        best = view.locator("rect.best")
        assert best.count() == 1 and best.bounding_box()["width"] > 40
        assert view.locator("tr.best td").first.inner_text().startswith("★ tracker.max_age=")
        browser.close()


def test_a_large_sweep_shows_every_setting_in_the_table_and_grid_and_the_best_ten_in_the_bars():
    runs = _runs({"tracker.max_age": [str(v) for v in range(8)], "tracker.n_init": [str(v) for v in range(8)]})
    text = page(runs)
    assert text.count("<tr") == 65 and len(re.findall(r'<rect class="(?:cell|best)"', text)) == 64
    assert text.count('class="curve"') == 10 * 3 and "the 10 best of 64 runs by HOTA" in text


def test_captions_give_the_frames_scored_not_those_tracked(tmp_path, mot15):
    """PETS09-S2L1 tracked whole (795 frames) is scored on its ground truth's 1-397: so says the page."""
    from mptjax.view.report import read_runs

    out = tmp_path / "run"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--out", str(out), "--quiet", "--eval"]) == 0
    (run,) = read_runs([out])
    assert run.frames == {"PETS09-S2L1": (1, 397)}
    assert "frames scored: PETS09-S2L1 1-397." in page([run]) and "unlike things" not in page([run])
    other = tmp_path / "other"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-200", "--out", str(other), "--quiet",
                 "--eval"]) == 0
    with pytest.warns(UserWarning, match="scored on different sequences or frames: ranking them compares"):
        runs = read_runs([out, other])
    assert "The runs were scored on different sequences or frames" in page(runs)
