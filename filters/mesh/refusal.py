"""The one way GENERATE and FITTING say no: the mesh is not a standing humanoid, and why."""
from __future__ import annotations


class Refusal(Exception):
    """Internal: the mesh is not a standing humanoid; carries the reason (prepare turns it into RefusedError)."""
