"""Clips of a rig run: which motions (with their AMCs) give one clip each, the clip options
(in place, frame range, frame rate, bind pose only), and each retargeted clip finished by them."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.registry import suffix as file_suffix
from lazyrig.model.rigged import Clip, RiggedMesh
@dataclass(frozen=True)
class ClipOptions:
    """What `lazyrig rig` does to every clip after retargeting (defaults: as the motion plays)."""

    in_place: bool = False  # root translation removed on the ground plane, vertical kept
    frames: tuple[int | None, int | None] | None = None  # [A, B) of the motion's frames, 0-based
    fps: float | None = None  # resample to this rate (slerp rotations, lerp translations)
    bind_pose_only: bool = False  # skin and skeleton, no animation

    @property
    def is_default(self) -> bool:
        """Whether every option is at its default (the clip plays as the motion does)."""
        return self == ClipOptions()


def parse_frame_range(text: str) -> tuple[int | None, int | None]:
    """'A:B' (0-based, B excluded; either side may be empty) as (A, B); InputError otherwise."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (int(x) if x.strip() else None for x in parts)
    except ValueError:
        raise InputError(None, f"--frames {text!r}: expected A:B, two frame numbers (0-based, B excluded), "
                               f"e.g. 0:120, 30: or :60") from None
    if (a is not None and a < 0) or (b is not None and b < 0):
        raise InputError(None, f"--frames {text!r}: frame numbers start at 0")
    if a is not None and b is not None and b <= a:
        raise InputError(None, f"--frames {text!r}: the end must be after the start")
    return a, b


def check_fps(fps: float | None) -> None:
    """--fps must be a positive, finite rate."""
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(None, f"--fps {fps!r}: must be a positive number of frames per second")


def frame_slice(frames: tuple[int | None, int | None] | None, n_frames: int, path: str) -> slice:
    """The frames kept of a clip of `n_frames`; InputError naming the motion when out of range."""
    if frames is None:
        return slice(0, n_frames)
    a = 0 if frames[0] is None else frames[0]
    b = n_frames if frames[1] is None else frames[1]
    if not (0 <= a < b <= n_frames):
        shown = f"{'' if frames[0] is None else frames[0]}:{'' if frames[1] is None else frames[1]}"
        raise InputError(path, f"--frames {shown} is outside its {n_frames} frames (valid: 0 <= A < B <= {n_frames})")
    return slice(a, b)


def same_skeleton_problem(first, other) -> str | None:
    """Why `other`'s skeleton cannot play on a rig fitted from `first` (joint names and
    hierarchy must be equal; bone lengths and axes may differ), or None."""
    a, b = first.motion.skeleton, other.motion.skeleton
    if tuple(a.names) != tuple(b.names):
        extra = [n for n in b.names if n not in set(a.names)][:3]
        missing = [n for n in a.names if n not in set(b.names)][:3]
        what = f"{b.n_joints} joints vs {a.n_joints}"
        if extra or missing:
            what += f"; not in the first: {extra}, missing: {missing}"
        else:
            what += "; same names in another order"
        return what
    if not np.array_equal(np.asarray(a.parents), np.asarray(b.parents)):
        j = int(np.flatnonzero(np.asarray(a.parents) != np.asarray(b.parents))[0])
        return f"joint {b.names[j]!r} has another parent"
    return None


def unique_clip_names(names: list[str]) -> list[str]:
    """Clip names made unique in order (a repeat gets _2, _3, ...)."""
    out, taken = [], set()
    for name in names:
        candidate, k = name or "motion", 1
        while candidate in taken:
            k += 1
            candidate = f"{name}_{k}"
        taken.add(candidate)
        out.append(candidate)
    return out


def clip_name(loaded) -> str:
    """A clip is named after its motion file's stem (the AMC's for an ASF with frames)."""
    return Path(str(loaded.amc_path or loaded.path)).stem


def finish_clip(rot: np.ndarray, trans: np.ndarray, frame_time: float, name: str, options: ClipOptions,
                up, path: str) -> Clip:
    """Frame range, in-place and resampling applied to one retargeted clip."""
    from lazyrig.animate.clip import remove_ground_motion, resample_clip  # here: a plain one-clip rig finishes none

    keep = frame_slice(options.frames, rot.shape[0], path)
    rot, trans = rot[keep], trans[keep].copy()
    if options.in_place:
        trans[:, 0] = remove_ground_motion(trans[:, 0], up)
    if options.fps is not None and rot.shape[0] > 1:
        rot, trans, frame_time = resample_clip(rot, trans, frame_time, options.fps)
    elif options.fps is not None:
        frame_time = 1.0 / float(options.fps)
    return Clip(name=name, frame_time=float(frame_time), rotations=rot, translations=trans)


def with_clips(rigged: RiggedMesh, clips: tuple[Clip, ...], bind_pose_only: bool) -> RiggedMesh:
    """`rigged` carrying `clips` (the single-clip fields mirror the first); bind pose only: no
    clips, and the single-clip fields hold one bind-pose frame."""
    if bind_pose_only:
        n = rigged.n_joints
        rot = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (1, n, 1))
        trans = rigged.bind_local_translations()[None].copy()
        return replace(rigged, anim_rotations=rot, anim_translations=trans, clips=())
    first = clips[0]
    return replace(rigged, frame_time=first.frame_time, anim_rotations=first.rotations,
                   anim_translations=first.translations, clips=tuple(clips),
                   metadata={**rigged.metadata, "clip": first.name})


def motion_pairs(motions: list[str], amcs: list[str]) -> list[tuple[str, str | None]]:
    """(motion, amc) per clip. One ASF with several --amc: one clip per AMC on that skeleton;
    several ASFs: as many --amc, paired in order; a BVH never takes an AMC."""
    asfs = [i for i, m in enumerate(motions) if file_suffix(m) == ".asf"]
    amcs = list(amcs or [])
    if not amcs:
        return [(m, None) for m in motions]
    if not asfs:
        raise InputError(amcs[0], "--amc needs an .asf skeleton among the motions")
    if len(asfs) == 1:
        i = asfs[0]
        return [(m, None) for m in motions[:i]] + [(motions[i], a) for a in amcs] + [(m, None) for m in motions[i + 1:]]
    if len(amcs) != len(asfs):
        raise InputError(amcs[0], f"{len(asfs)} .asf motions but {len(amcs)} --amc files: give one --amc per .asf, in order")
    pairs, k = [], 0
    for i, m in enumerate(motions):
        if i in asfs:
            pairs.append((m, amcs[k]))
            k += 1
        else:
            pairs.append((m, None))
    return pairs


def rest_pose_warning(loaded) -> str | None:
    """The warning for an ASF skeleton read without AMC frames (rest pose only), or None."""
    if loaded.format == "asf" and loaded.amc_path is None:
        return (f"{loaded.path}: an ASF skeleton without --amc has no frames: the rig holds the rest pose only "
                f"(1 frame); give the motion with --amc FILE.amc")
    return None
