"""Estimators: FMG windows (H x 32) -> elbow and wrist positions relative to the shoulder."""
