"""Scoring: the predictions format, COCO RLE, metrics, the evaluator and the leaderboard (no simulator, no torch)."""
