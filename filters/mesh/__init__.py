"""GENERATE and FITTING on the mesh: read, clean and decimate, body frame, planar sections, contours, limbs, k-lines, symmetry; `prepare` runs them and caches the result."""
