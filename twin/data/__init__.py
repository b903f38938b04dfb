"""Datasets: twin sessions on disk (NPZ + JSON manifest), windows, normalisation, splits."""
