"""Counts (outputs.counts, `mptjax track --count-line / --zone`) on hand-made scenes."""

import json

import numpy as np
import pytest

from mptjax.cli import main
from mptjax.io import mot
from mptjax.outputs.counts import Counter, CountError, CountLine, Zone, summary


def _track(track_id, feet, frames=None, w=20.0, h=60.0):
    """Rows [K, 7] of one track whose boxes' bottom centres are ``feet`` [K, 2], frames 1.. (or given)."""
    feet = np.asarray(feet, float)
    frames = np.arange(1, len(feet) + 1) if frames is None else np.asarray(frames)
    return np.c_[frames, np.full(len(feet), track_id), feet[:, 0] - w / 2, feet[:, 1] - h, np.full(len(feet), w),
                 np.full(len(feet), h), np.ones(len(feet))]


LINE = CountLine((100.0, 200.0), (300.0, 200.0), margin=0.0)    # drawn left to right: in = downwards; no band


def _scene():
    return np.concatenate([
        _track(1, [(150, 180 + 10 * k) for k in range(5)]),           # down, on the line at 3: in at frame 4
        _track(2, [(250, 230 - 10 * k) for k in range(6)]),           # up, on the line at 4: out at frame 5
        _track(3, [(400, 180 + 10 * k) for k in range(5)]),           # down, right of the line's end: nothing
        _track(4, [(200, 195), (200, 205), (200, 195), (200, 205)]),  # jitter: in, out, in
        _track(5, [(120, 190), (120, 200), (120, 200), (120, 215)]),  # onto the line, then down: one in, frame 4
    ])


def test_a_line_counts_in_and_out_by_direction_between_its_ends():
    events = Counter([LINE]).add(_scene())
    assert [(e.frame, e.track_id, e.what) for e in events] == [
        (2, 4, "in"), (3, 4, "out"), (4, 1, "in"), (4, 4, "in"), (4, 5, "in"), (5, 2, "out")]
    counted = summary(_scene(), [LINE], [], (1, 6), 10.0)
    assert counted["lines"] == [{"name": "line 1", "line": [100.0, 200.0, 300.0, 200.0], "margin": 0.0,
                                 "in": 4, "out": 2}]


def test_the_band_around_a_line_keeps_jitter_from_counting():
    """Beyond 0.2 box heights (12 px for these 60 px boxes) a side counts: the jitter of +-10
    px counts nothing, the walk through counts once, when it is 12 px past the line."""
    line = CountLine((100.0, 200.0), (300.0, 200.0), margin=0.2)
    rows = np.concatenate([_track(1, [(200, 200 + 10 * (-1) ** k) for k in range(8)]),
                           _track(2, [(150, 170 + 5 * k) for k in range(12)])])
    # track 2's feet reach y 215 (> 212) at frame 10
    assert [(e.frame, e.track_id, e.what) for e in Counter([line]).add(rows)] == [(10, 2, "in")]


def test_events_do_not_depend_on_how_the_rows_arrive():
    """A live run hands the counter each step's final rows: any order between calls, each
    track's in frame order over them (a track's tentative rows come at once when confirmed)."""
    rows = _scene()
    counter, events = Counter([LINE], [Zone(((90.0, 150.0), (260.0, 150.0), (260.0, 260.0), (90.0, 260.0)))]), []
    for frame in range(1, 7):          # frame by frame, but track 5's first three rows only at frame 3
        here = rows[(rows[:, 0] == frame) & ~((rows[:, 1] == 5) & (rows[:, 0] < 3))]
        if frame == 3:
            here = np.r_[rows[(rows[:, 1] == 5) & (rows[:, 0] < 3)], here][::-1]
        events += counter.add(here)
    zone = Zone(((90.0, 150.0), (260.0, 150.0), (260.0, 260.0), (90.0, 260.0)))
    assert sorted(events) == Counter([LINE], [zone]).add(rows)


def test_a_zone_counts_who_is_inside_each_frame_and_for_how_long():
    zone = Zone(((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)), "door")
    rows = np.concatenate([
        _track(1, [(50, 50)] * 4),                                        # inside frames 1-4
        _track(2, [(150, 50), (100, 50), (50, 50), (150, 50)]),           # the edge counts: inside 2-3
        _track(3, [(150, 150)] * 4),                                      # never
    ])
    counted = summary(rows, [], [zone], (1, 5), 2.0)
    z, = counted["zones"]
    assert z["inside_per_frame"] == [1, 2, 2, 1, 0] and z["max_inside"] == 2 and z["at_frame"] == 2
    assert z["mean_inside"] == 1.2 and z["tracks"] == 2
    assert z["dwell"] == [{"id": 1, "first": 1, "last": 4, "frames": 4, "seconds": 2.0},
                          {"id": 2, "first": 2, "last": 3, "frames": 2, "seconds": 1.0}]
    assert counted["events"] == [[1, 1, "door", "enter"], [2, 2, "door", "enter"], [4, 2, "door", "leave"]]


def test_malformed_lines_and_zones_say_what_is_wrong():
    for text, message in (("1,2,3", "expected x1,y1,x2,y2 \\(4 numbers\\), got 3"), ("1,a,3,4", "expected numbers"),
                          ("5,5,5,5", "its two ends are the same point"), ("1,2,nan,4", "must be finite")):
        with pytest.raises(CountError, match=message):
            CountLine.parse(text)
    for text, message in (("0,0,1,1", "3 or more points, got 4 numbers"), ("0,0,1,1,2,2", "enclose no area"),
                          ("0,0,1,1,2", "got 5 numbers")):
        with pytest.raises(CountError, match=message):
            Zone.parse(text)


def _walkers_sequence(tmp_path):
    """A det.txt sequence: one person walking down across y = 200 and one up, 30 frames."""
    seq = tmp_path / "WALK"
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=WALK\nframeRate=10\nseqLength=30\nimWidth=640\nimHeight=480\n")
    lines = []
    for f in range(1, 31):
        lines.append(f"{f},-1,140,{100 + 6 * f - 60},20,60,0.95,-1,-1,-1\n")    # feet y 100 + 6f: down
        lines.append(f"{f},-1,240,{320 - 6 * f - 60},20,60,0.95,-1,-1,-1\n")    # feet y 320 - 6f: up
    (seq / "det" / "det.txt").write_text("".join(lines))
    return seq


def test_track_counts_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["track", str(_walkers_sequence(tmp_path)), "--out", str(out), "--quiet",
                 "--count-line", "100,200,300,200", "--zone", "100,150,300,150,300,250,100,250"]) == 0
    assert "counts, WALK: line 1 in 1, out 1; zone 1 at most 2 inside" in capsys.readouterr().err
    counts = json.loads((out / "counts.json").read_text())["sequences"]["WALK"]
    assert [(c["in"], c["out"]) for c in counts["lines"]] == [(1, 1)]
    rows = mot.read_results(out / "WALK.txt")
    assert sum(counts["zones"][0]["inside_per_frame"]) == len(rows[(rows[:, 3] + rows[:, 5] >= 150)
                                                                    & (rows[:, 3] + rows[:, 5] <= 250)])
    # both walkers' feet are in the band for (250 - 150) / 6 + 1 frames: 17, at 10 fps 1.7 s
    assert [d["seconds"] for d in counts["zones"][0]["dwell"]] == [1.7, 1.7]
    summary_counts = json.loads((out / "summary.json").read_text())["counts"]["WALK"]
    assert summary_counts["lines"] == counts["lines"] and "dwell" not in summary_counts["zones"][0]
    csv = (out / "counts.csv").read_text().splitlines()
    assert csv[0] == "sequence,frame,id,counter,event" and len(csv) == 1 + summary_counts["events"]
    assert {line.split(",")[4] for line in csv[1:]} == {"in", "out", "enter", "leave"}


def test_a_malformed_count_line_is_one_line_and_exit_2_before_any_work(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["track", str(_walkers_sequence(tmp_path)), "--out", str(out), "--count-line", "1,2,3"]) == 2
    assert "--count-line '1,2,3': expected x1,y1,x2,y2 (4 numbers), got 3" in capsys.readouterr().err
    assert not out.exists()


def test_the_annotated_video_draws_the_lines_and_zones(tmp_path, mot15, pets_video):
    import cv2

    from mptjax.io.frames import open_source

    video = tmp_path / "annotated.avi"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--video", str(pets_video), "--frames", "1-10", "--out",
                 str(tmp_path / "run"), "--quiet", "--video-out", str(video), "--count-line", "20,500,700,500",
                 "--zone", "600,300,700,300,700,400"]) == 0
    capture = cv2.VideoCapture(str(video))
    for _ in range(5):
        ok, drawn = capture.read()
    _, original = next(open_source(pets_video).frames(5, 5))
    yellow = lambda pixels: (pixels[..., 0] < 90) & (pixels[..., 1] > 170) & (pixels[..., 2] > 170)   # noqa: E731
    assert ok and yellow(drawn[500, 100:600]).mean() > 0.9 and yellow(original[500, 100:600]).mean() < 0.1
    assert yellow(drawn[300, 620:680]).mean() > 0.9                  # the zone's top edge
