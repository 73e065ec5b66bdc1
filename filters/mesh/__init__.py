"""GENERATE and FITTING on the mesh: read, clean and decimate, body frame, planar sections, contours, limbs, k-lines, symmetry; `prepare` runs them and caches the result."""

# The working mesh's size: enough faces for smooth sections of a human body, few enough to cut fast.
# Here (no numpy) so the CLI's defaults and help do not load the mesh stage.
DEFAULT_FACE_BUDGET = 50_000
