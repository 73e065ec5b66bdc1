"""SEMANTICS and MATCH: joint quadruples, the motion's anatomy, landmarks on the mesh, the fit.

semantics (quadruples; facing, upright, joint_tree its parts) -> motion_anatomy (limbs and
landmark joints; motion_limbs) -> landmarks (mesh landmarks; leg_landmarks, arm_landmarks,
mirror_landmarks, polyline, landmark) -> match (`fit_skeleton`). Tuning: thresholds.
"""
