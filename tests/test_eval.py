"""Scoring: hand-computed cases, and TrackEval's own numbers on the same files."""

from pathlib import Path

import numpy as np
import pytest

from mptjax import config
from mptjax.cli import main
from mptjax.eval import evaluate_sequences
from mptjax.eval.data import EvalInputError
from mptjax.eval.evaluate import SequenceInput, crop_frames, score_results_folder
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences

DATA = Path(__file__).parent / "data"


@pytest.fixture
def trackeval_reference():
    """TrackEval's own scorer (a test-only package, `make install-test`), imported on request."""
    import trackeval_reference

    return trackeval_reference

# TrackEval field name for each of ours (HOTA-family values are means over alphas there).
FIELD_MAP = {"HOTA": "HOTA", "DetA": "DetA", "AssA": "AssA", "LocA": "LocA", "DetRe": "DetRe",
             "DetPr": "DetPr", "AssRe": "AssRe", "AssPr": "AssPr", "OWTA": "OWTA",
             "HOTA(0)": "HOTA(0)", "LocA(0)": "LocA(0)", "MOTA": "MOTA", "MOTP": "MOTP",
             "MODA": "MODA", "TP": "CLR_TP", "FP": "CLR_FP", "FN": "CLR_FN", "IDSW": "IDSW",
             "MT": "MT", "PT": "PT", "ML": "ML", "Frag": "Frag", "IDF1": "IDF1", "IDR": "IDR",
             "IDP": "IDP", "IDTP": "IDTP", "IDFN": "IDFN", "IDFP": "IDFP"}


def assert_same_as_trackeval(ours, theirs):
    for seq, metrics in ours.items():
        ref = theirs["COMBINED_SEQ" if seq == "COMBINED" else seq]
        for field, ref_field in FIELD_MAP.items():
            value = ref[ref_field]
            value = float(np.mean(value)) if np.ndim(value) else float(value)
            assert metrics[field] == pytest.approx(value, rel=1e-12, abs=1e-12), (seq, field)
        for curve in ("HOTA", "DetA", "AssA"):       # per alpha (the report's plot), 19 values
            np.testing.assert_allclose(metrics[f"{curve}_alpha"], ref[curve], rtol=1e-12, atol=1e-12)


def tables(rows):
    return np.asarray(rows, dtype=float)


def hand_case():
    gt = [[f, 1, 10 * f, 0, 10, 20, 1, -1, -1, -1] for f in range(1, 5)]
    gt += [[f, 2, 100, 50, 10, 20, 1, -1, -1, -1] for f in range(1, 5)]
    res = [[1, 1, 10, 0, 10, 20, 1, -1, -1, -1], [2, 1, 20, 0, 10, 20, 1, -1, -1, -1],
           [3, 2, 30, 0, 10, 20, 1, -1, -1, -1], [4, 2, 40, 0, 10, 20, 1, -1, -1, -1]]
    res += [[f, 3, 100, 50, 10, 20, 1, -1, -1, -1] for f in (1, 2, 4)]
    res += [[4, 4, 300, 300, 10, 20, 1, -1, -1, -1]]                      # a false positive
    return tables(gt), tables(res)


def test_hand_computed_clear_and_identity():
    gt, res = hand_case()
    m = evaluate_sequences([SequenceInput("hand", gt, res, 4)], benchmark="MOT15")["hand"]
    assert (m["TP"], m["FN"], m["FP"], m["IDSW"], m["Frag"]) == (7, 1, 1, 1, 1)
    assert (m["MT"], m["PT"], m["ML"]) == (1, 1, 0)
    assert m["MOTA"] == pytest.approx((7 - 1 - 1) / 8)
    assert m["MOTP"] == pytest.approx(1.0)
    assert m["IDTP"] == 5 and m["IDF1"] == pytest.approx(2 * 5 / 16)


def test_perfect_tracking_scores_one():
    gt, _ = hand_case()
    m = evaluate_sequences([SequenceInput("p", gt, gt, 4)], benchmark="MOT15")["p"]
    assert m["MOTA"] == m["IDF1"] == pytest.approx(1.0)
    assert m["HOTA"] == pytest.approx(1.0) and m["IDSW"] == 0


def test_empty_results_and_empty_gt():
    gt, res = hand_case()
    m = evaluate_sequences([SequenceInput("e", gt, np.zeros((0, 10)), 4)], "MOT15")["e"]
    assert (m["FN"], m["TP"], m["HOTA"], m["ML"]) == (8, 0, 0.0, 2)
    m = evaluate_sequences([SequenceInput("e", np.zeros((0, 10)), res, 4)], "MOT15")["e"]
    assert m["FP"] == len(res)


def test_hand_case_matches_trackeval(tmp_path, trackeval_reference):
    gt, res = hand_case()
    ours = evaluate_sequences([SequenceInput("hand", gt, res, 4)], benchmark="MOT15")
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path, [("hand", gt, res, 4)]))


def test_fixed_result_file_matches_trackeval(tmp_path, mot15, trackeval_reference):
    gt = mot.read_ground_truth(mot15 / "TUD-Campus" / "gt" / "gt.txt")
    res = mot.read_results(DATA / "TUD-Campus.mptjax-default.txt")
    ours = evaluate_sequences([SequenceInput("TUD-Campus", gt, res, 71)], benchmark="MOT15")
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path, [("TUD-Campus", gt, res, 71)]))


def test_multi_sequence_combination_matches_trackeval(tmp_path, mot15, trackeval_reference):
    cfg = config.load(None, ["tracker.output_boxes=detection"])
    seqs = [load_sequence(mot15 / "TUD-Stadtmitte"), load_sequence(mot15 / "PETS09-S2L1",
                                                                   (1, 397))]
    results, _ = track_sequences(seqs, cfg, progress=None)
    inputs = []
    for s in seqs:
        gt = mot.read_ground_truth(s.gt_path)
        inputs.append((s.name, crop_frames(gt, 1, s.last_frame),
                       crop_frames(results[s.name], 1, s.last_frame), s.num_frames))
    ours = evaluate_sequences([SequenceInput(*x) for x in inputs], benchmark="MOT15")
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path, inputs))


def mot17_case():
    """9-column gt: pedestrians (1), a distractor (8), a static person (7), a zero-marked
    pedestrian, with tracker boxes on all of them."""
    gt, res = [], []
    for f in range(1, 6):
        gt += [[f, 1, 10 + 5 * f, 10, 20, 50, 1, 1, 1.0], [f, 2, 200, 10, 20, 50, 1, 8, 0.5],
               [f, 3, 300, 10, 20, 50, 1, 7, 1.0], [f, 4, 400, 10, 20, 50, 0, 1, 0.2]]
        res += [[f, 1, 11 + 5 * f, 10, 20, 50, 0.9, -1, -1, -1],
                [f, 2, 201, 11, 20, 50, 0.9, -1, -1, -1],
                [f, 3, 301, 10, 20, 50, 0.9, -1, -1, -1],
                [f, 4, 400, 10, 20, 50, 0.9, -1, -1, -1]]
    return tables(gt), tables(res)


def test_mot17_distractor_removal_matches_trackeval(tmp_path, trackeval_reference):
    gt, res = mot17_case()
    ours = evaluate_sequences([SequenceInput("MOT17-XX", gt, res, 5)], benchmark="auto")
    assert ours["MOT17-XX"]["benchmark"] == "MOT17"
    # Boxes on the distractor and the static person are dropped; the one on the
    # zero-marked pedestrian stays and counts as a false positive.
    assert (ours["MOT17-XX"]["TP"], ours["MOT17-XX"]["FP"]) == (5, 5)
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path, [("MOT17-XX", gt, res, 5)],
                                                 benchmark="MOT17", do_preproc=True))


def test_duplicate_ids_and_frames_past_the_end_are_errors():
    gt, res = hand_case()
    dup = np.vstack([res, res[:1]])
    with pytest.raises(EvalInputError, match="id 1 occurs twice in frame 1"):
        evaluate_sequences([SequenceInput("d", gt, dup, 4)], "MOT15")
    with pytest.raises(EvalInputError, match="frame 4, past the sequence's 3 frames"):
        evaluate_sequences([SequenceInput("d", gt, res, 3)], "MOT15")


def test_sort_output_scores_its_published_tud_campus_row(tmp_path, mot15, trackeval_reference):
    # SORT (simple-online-realtime-tracking, defaults) on the public detections, saved once
    # by experiments/compare.py's run_sort. Bewley et al. publish MOTA 62.7, MOTP 73.7,
    # FP 15, FN 113, ID switches 6, fragmentations 9 for TUD-Campus.
    gt = mot.read_ground_truth(mot15 / "TUD-Campus" / "gt" / "gt.txt")
    res = mot.read_results(DATA / "TUD-Campus.sort.txt")
    ours = evaluate_sequences([SequenceInput("TUD-Campus", gt, res, 71)], benchmark="MOT15")
    m = ours["TUD-Campus"]
    assert round(100 * m["MOTA"], 1) == 62.7 and round(100 * m["MOTP"], 1) == 73.7
    assert (m["FP"], m["FN"], m["IDSW"], m["Frag"]) == (15, 113, 6, 9)
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path, [("TUD-Campus", gt, res, 71)]))


def test_mot17_first_halves_score_as_trackeval_through_the_cli(tmp_path, mot17, capsys, trackeval_reference):
    """`mptjax track` on MOT17 sequences (whole, with their gmc.txt) then `mptjax eval --benchmark
    MOT17`: frames after the gt's last (the held-out second halves) are not scored, said in one
    line each, and the numbers are TrackEval's on the first halves, digit for digit."""
    names = ("MOT17-05", "MOT17-09")
    out = tmp_path / "run"
    assert main(["track", *(str(mot17 / n) for n in names), "--out", str(out), "--quiet"]) == 0
    with pytest.warns(UserWarning) as caught:
        ours = score_results_folder(out, mot17, benchmark="MOT17")
    said = sorted(str(w.message) for w in caught)
    assert said == ["MOT17-05: scoring frames 1-419: the ground truth ends at frame 419, frames 420-837 are "
                    "not scored (--frames 1-837 scores them as false positives)",
                    "MOT17-09: scoring frames 1-263: the ground truth ends at frame 263, frames 264-525 are "
                    "not scored (--frames 1-525 scores them as false positives)"]
    inputs = []
    for name in names:
        half = mot.read_seqinfo(mot17 / name / "seqinfo.ini").length // 2 + 1
        inputs.append((name, mot.read_ground_truth(mot17 / name / "gt" / "gt.txt"),
                       crop_frames(mot.read_results(out / f"{name}.txt"), 1, half), half))
    assert_same_as_trackeval(ours, trackeval_reference.run_trackeval(tmp_path / "te", inputs, benchmark="MOT17",
                                                                     do_preproc=True))
    assert ours["MOT17-05"]["benchmark"] == "MOT17" and ours["COMBINED"]["HOTA"] > 0.4
    with pytest.warns(UserWarning, match="frames 420-837 are not scored"):
        assert main(["eval", str(out), "--gt", str(mot17), "--benchmark", "MOT17"]) == 0
    assert "COMBINED" in capsys.readouterr().out


def test_frame_errors_are_the_clear_counts_frame_by_frame():
    """The viewer's errors: CLEAR's misses, false positives and ID switches, where they are."""
    from mptjax.eval.evaluate import frame_errors

    gt, res = hand_case()
    errors, totals = frame_errors(gt, res, 1, 4)
    ours = evaluate_sequences([SequenceInput("hand", gt, res, 4)])["hand"]
    assert totals == {k: ours[k] for k in ("FN", "FP", "IDSW")}
    assert errors[3]["miss"] == [[100.0, 50.0, 10.0, 20.0]]          # person 2 missed in frame 3
    assert errors[3]["idsw"] == [[2.0, 30.0, 0.0, 10.0, 20.0]]       # person 1 taken over by track 2
    assert errors[4]["fp"] == [[4.0, 300.0, 300.0, 10.0, 20.0]]
    assert sum(len(e["miss"]) for e in errors.values()) == totals["FN"]
