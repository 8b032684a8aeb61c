"""Tracking: the tool tracker (mask, point tracks, rigid solve, refinement) and hand keypoint tracks."""
