"""GENERATE and FITTING on the mesh: read and clean (io), decimate, planar sections (slicing,
contours), body frame (frame: legs, torso, tubes), limbs re-cut (skeleton: march, arms, lobe,
plausibility, assembly), k-lines, symmetry; `prepare` runs them and caches the result. Every
tuning number is a field of `thresholds.MESH_THRESHOLDS`."""

# The working mesh's size: enough faces for smooth sections of a human body, few enough to cut fast.
# Here (no numpy) so the CLI's defaults and help do not load the mesh stage.
DEFAULT_FACE_BUDGET = 50_000
