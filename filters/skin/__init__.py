"""ATTACH: skin weights (Gaussians of distance or bone heat) and their metrics."""
