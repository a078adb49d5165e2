"""`mptjax view`'s page in headless Chromium: click a person, see the selection, export their
trajectory; the timeline, its error markers and the track list. `make test` installs Chromium and
Playwright."""

import json
import re
import shutil
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from mptjax.cli import main
from mptjax.io import mot
from mptjax.io.frames import open_source
from mptjax.view.server import Viewer

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


@pytest.fixture()
def served(tmp_path, mot15, pets_video):
    from mptjax.cli import main

    out = tmp_path / "run"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-15", "--out", str(out), "--quiet"]) == 0
    rows = mot.read_results(out / "PETS09-S2L1.txt")
    viewer = Viewer(open_source(pets_video), rows, 1, 15)
    url = viewer.serve(0)
    yield url, rows[:, :7]
    viewer.close()


def test_click_selects_a_person_and_exports_their_trajectory(served):
    from playwright.sync_api import sync_playwright

    url, rows = served
    first = rows[rows[:, 0] == rows[:, 0].min()]
    track_id, x, y, w, h = int(first[0, 1]), *first[0, 2:6]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        page = browser.new_page(viewport={"width": 1000, "height": 800})
        page.goto(url)
        page.wait_for_selector("body[data-ready='1']")
        page.wait_for_function(f"document.getElementById('view').dataset.frame == '{int(first[0, 0])}'")
        box = page.locator("#view").bounding_box()
        scale = box["width"] / 768
        page.mouse.click(box["x"] + (x + w / 2) * scale, box["y"] + (y + h / 2) * scale)
        page.wait_for_function("document.getElementById('selected').textContent.startsWith('Selected')")
        assert page.text_content("#selected") == f"Selected: track {track_id}"
        assert page.is_visible("#exports")
        csv_href = page.get_attribute("#csv", "href")
        with page.expect_download() as download:
            page.click("#json")
        exported = json.loads(Path(download.value.path()).read_text())
        browser.close()
    assert exported["id"] == track_id and {r["id"] for r in exported["rows"]} == {track_id}
    np.testing.assert_allclose([r["x"] for r in exported["rows"]], rows[rows[:, 1] == track_id][:, 2], atol=1e-3)
    csv = urllib.request.urlopen(url.rstrip("/") + csv_href).read().decode()
    assert csv.splitlines()[0] == "frame,id,x,y,w,h,score"
    assert len(csv.splitlines()) == 1 + int((rows[:, 1] == track_id).sum())
    video = urllib.request.urlopen(url.rstrip("/") + csv_href.replace("csv", "avi")).read()
    assert video[:4] == b"RIFF" and len(video) > 10_000


def test_server_answers_bad_requests_and_stays_on_loopback(served):
    url, _ = served
    assert url.startswith("http://127.0.0.1:")
    for path, status in (("/export?id=99999&format=csv", 404), ("/export?format=csv", 400), ("/frame/999.jpg", 404),
                         ("/nothing", 404)):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(url.rstrip("/") + path)
        assert err.value.code == status
    meta = json.loads(urllib.request.urlopen(url + "meta.json").read())
    assert (meta["first"], meta["last"], meta["width"], meta["height"]) == (1, 15, 768, 576)


def test_server_refuses_other_host_names_and_says_when_a_port_is_taken(served, mot15, pets_video, tmp_path,
                                                                        capsys):
    # DNS rebinding: a page on another name pointed at 127.0.0.1 sends its own Host header.
    url, _ = served
    for host, status in (("evil.example:80", 403), (url.split("//")[1].rstrip("/"), 200)):
        request = urllib.request.Request(url + "meta.json", headers={"Host": host})
        if status == 200:
            assert urllib.request.urlopen(request).status == 200
        else:
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(request)
            assert err.value.code == 403
    from mptjax.cli import main

    port = url.rstrip("/").rsplit(":", 1)[1]
    results = str(tmp_path / "run" / "PETS09-S2L1.txt")
    for argv, message in ((["--port", port], f"port {port} on 127.0.0.1 is in use: pass --port"),
                          (["--port", "70000"], "a port is 0-65535")):
        assert main(["view", results, str(pets_video), "--frames", "1-3", *argv]) == 2
        assert message in capsys.readouterr().err


def test_results_not_of_the_video_are_said_and_exports_keep_to_the_track(tmp_path, pets_video, capsys):
    """Rows past the frames shown and boxes outside the picture: one line each. The highlighted
    video of a track holds the track's frames only; `mptjax view` shows the run's frames."""
    rows = np.array([[f, 1, 100 + f, 100, 40, 100, 1] for f in range(3, 9)]
                    + [[f, 2, 5000, 100, 40, 100, 1] for f in range(3, 5)] + [[40, 3, 10, 10, 40, 100, 1]], float)
    with pytest.warns(UserWarning) as said:
        viewer = Viewer(open_source(pets_video), rows, 1, 10)
    messages = [str(w.message) for w in said]
    assert any("1 row(s) for frames 40-40, but PETS09-S2L1 is shown on frames 1-10" in m for m in messages)
    assert any("2 result box(es) lie wholly outside the 768x576 frames" in m for m in messages)
    video, _ = viewer.export(1, "avi")
    path = tmp_path / "track1.avi"
    path.write_bytes(video)
    assert len(list(open_source(path).frames())) == 6            # frames 3-8, not 1-10
    from mptjax.cli.view import frames_to_show

    assert frames_to_show(rows[:6], None) == (3, 8) and frames_to_show(rows, (1, 5)) == (1, 5)
    assert frames_to_show(rows[:0], None) == (1, None)


def test_the_timeline_seeks_and_its_error_markers_are_the_scorers(tmp_path, mot15, pets_video, capsys):
    """With ground truth (found beside a run directory's sequence), the timeline marks every
    miss, false positive and ID switch that CLEAR counts; clicking it seeks there, n and i go to
    the next error and ID switch, the track list has a row (and a thumbnail) per track."""
    import warnings

    from playwright.sync_api import sync_playwright

    from mptjax.cli.view import ground_truth
    from mptjax.eval.evaluate import frame_errors, score_tables

    out = tmp_path / "run"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-120", "--out", str(out), "--quiet"]) == 0
    results = out / "PETS09-S2L1.txt"
    rows, gt = mot.read_results(results), ground_truth(results, None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scored = score_tables([("PETS09-S2L1", gt, rows, 1, 120)])["PETS09-S2L1"]
    errors, totals = frame_errors(gt, rows, 1, 120)
    assert totals == {k: scored[k] for k in ("FN", "FP", "IDSW")} and scored["IDSW"] > 0
    viewer = Viewer(open_source(pets_video), rows, 1, 120, gt=gt)
    url = viewer.serve(0)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
            page = browser.new_page(viewport={"width": 1200, "height": 950})
            page.goto(url)
            page.wait_for_selector("body[data-ready='1']")
            counts = {k: page.locator(f"#timeline rect.err-{k}").count() for k in ("miss", "fp", "idsw")}
            assert counts == {"miss": scored["FN"], "fp": scored["FP"], "idsw": scored["IDSW"]}
            assert page.is_visible("#legend") and "a person missed" in page.inner_text("#legend")
            assert page.locator("#tracklist tr").count() == 1 + len(np.unique(rows[:, 1]))
            frame = lambda: int(page.get_attribute("#view", "data-frame"))
            after_first = min(f for f in errors if f > 1)         # the page opens on frame 1
            page.keyboard.press("n")
            page.wait_for_function(f"document.getElementById('view').dataset.frame == '{after_first}'")
            first_switch = min(f for f, e in errors.items() if e["idsw"] and f > after_first)
            page.keyboard.press("i")
            page.wait_for_function(f"document.getElementById('view').dataset.frame == '{first_switch}'")
            box = page.locator("#timeline").bounding_box()
            page.mouse.click(box["x"] + 40 + 0.5 * (box["width"] - 46), box["y"] + 5)   # the middle: frame ~60
            page.wait_for_function("Math.abs(Number(document.getElementById('view').dataset.frame) - 60) <= 1")
            assert abs(frame() - 60) <= 1
            browser.close()
        first_id = int(rows[0, 1])
        thumb = urllib.request.urlopen(f"{url}thumb/{first_id}.jpg").read()
        assert thumb[:2] == b"\xff\xd8"
    finally:
        viewer.close()


def test_ground_truth_is_taken_from_gt_root_or_the_run_and_a_missing_one_said(tmp_path, mot15):
    from mptjax.cli.view import ground_truth
    from mptjax.io.sequence import SequenceError

    results = tmp_path / "PETS09-S2L1.txt"
    results.write_text("1,1,10,10,20,40,1,-1,-1,-1\n")
    assert ground_truth(results, None) is None                      # no run.json beside it, no --gt
    assert len(ground_truth(results, mot15)) > 1000
    with pytest.raises(SequenceError, match=r"--gt .*: no ground truth for PETS09-S2L1 \("):
        ground_truth(results, tmp_path)
    (tmp_path / "run.json").write_text("{not json")                 # a broken record: one line
    with pytest.raises(SequenceError, match=r"run.json: not valid JSON"):
        ground_truth(results, None)


def test_the_terminal_line_says_the_errors_in_words(tmp_path, mot15, pets_video, monkeypatch, capsys):
    """`mptjax view --gt` prints one readable line (it printed a Python dict), then stops on Ctrl-C."""
    import mptjax.cli.view

    results = tmp_path / "PETS09-S2L1.txt"
    results.write_text("".join(f"{f},1,10,10,20,40,1,-1,-1,-1\n" for f in range(1, 6)))

    def interrupted(_):
        raise KeyboardInterrupt

    monkeypatch.setattr(mptjax.cli.view.time, "sleep", interrupted)
    main(["view", str(results), str(pets_video), "--gt", str(mot15), "--port", "0"])
    line = capsys.readouterr().out.strip().splitlines()[0]
    assert re.search(r"against the ground truth: \d+ missed, \d+ false positives, \d+ ID switches\)$", line), line
    assert "{" not in line
