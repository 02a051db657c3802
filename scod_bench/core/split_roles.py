"""What each split of a release is for, stated once (tables, the demo and ``evaluate-all`` read it here)."""

from __future__ import annotations

TEST_SPLITS = ("test-id", "test-gen", "test-gen-scene", "test-gen-object", "test-gen-fov")
"""The test splits, in the order tables show them: in distribution, then the held-out factors together
(unseen scenes, objects and a 90 degree field of view), then each factor alone."""
MAIN_TEST_SPLITS = TEST_SPLITS[:2]
"""The splits of the leaderboard's main table and the paper's Table 1 columns."""
VALIDATION_SPLIT = "val"
"""Model selection and fitting (never a test split; ``--val`` of ``train`` and ``calibrate``)."""
