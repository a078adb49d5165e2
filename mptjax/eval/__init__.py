"""MOTChallenge scoring (CLEAR MOT, Identity, HOTA), number for number as TrackEval.

We re-implement TrackEval's ``MotChallenge2DBox`` preprocessing and its CLEAR, Identity and
HOTA metrics in NumPy/SciPy instead of depending on the ``trackeval`` wheel, whose declared
requirements (the GUI build of OpenCV, pycocotools, matplotlib) clash with
opencv-python-headless. The tests score the same files with TrackEval itself and require
identical numbers.
"""

from mptjax.eval.evaluate import (
    SUMMARY_FIELDS,
    combined_metrics,
    evaluate_sequences,
    format_table,
    score_tables,
    sequence_counts,
)

__all__ = ["SUMMARY_FIELDS", "combined_metrics", "evaluate_sequences", "format_table", "score_tables",
           "sequence_counts"]
