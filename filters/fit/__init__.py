"""SEMANTICS and MATCH: joint quadruples, the motion's anatomy, landmarks on the mesh, the fit."""
