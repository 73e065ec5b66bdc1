"""COMPUTE_TRANS: the motion's rotations retargeted onto the fitted rest pose."""
