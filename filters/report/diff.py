"""Compare two rig reports, two batch summaries or two batch output folders, for CI.

Equal within tolerance means: every joint of both reports moved by at most `tol` x body
height, the same joints exist and the same ones are matched, and (for batches) the same scans
exist with the same statuses. Timings, tool versions, output paths and hashes never count.
Each difference is one `Change` with a kind, the scan and joint it concerns, and a message.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from lazyrig.errors import InputError

REPORT_SCHEMA = "lazyrig.report/1"
SUMMARY_SCHEMA = "lazyrig.batch/1"


@dataclass(frozen=True)
class Change:
    kind: str  # joint_moved | joint_unmatched | joint_matched | joint_added | joint_removed |
    #            scan_added | scan_removed | status_changed | report_missing
    message: str
    scan: str | None = None
    joint: str | None = None
    moved: float | None = None  # fraction of body height (joint_moved)
    base: str | None = None
    new: str | None = None


@dataclass(frozen=True)
class Loaded:
    kind: str  # "report" | "summary"
    data: dict
    folder: Path  # where relative report paths of a summary resolve
    path: str


def load_any(path: str | os.PathLike) -> Loaded:
    """A report or summary from a JSON file, or the summary.json of an output folder."""
    p = Path(path)
    if p.is_dir():
        if (p / "summary.json").is_file():
            p = p / "summary.json"
        elif (p / "report.json").is_file():
            p = p / "report.json"
        else:
            raise InputError(str(path), "folder has neither summary.json nor report.json")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(str(p), "no such file") from None
    except OSError as exc:
        raise InputError(str(p), exc.strerror or "cannot read") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = getattr(exc, "lineno", None)
        raise InputError(str(p), f"not valid JSON: {exc}", line) from None
    if not isinstance(data, dict):
        raise InputError(str(p), "expected a JSON object")
    schema = data.get("schema")
    if schema == SUMMARY_SCHEMA or (schema is None and isinstance(data.get("scans"), list)):
        return Loaded("summary", data, p.parent, str(p))
    if schema == REPORT_SCHEMA or (schema is None and isinstance(data.get("joints"), list)):
        if not isinstance(data.get("joints"), list):
            raise InputError(str(p), "report has no joints list")
        return Loaded("report", data, p.parent, str(p))
    raise InputError(str(p), f"neither a lazyrig report ({REPORT_SCHEMA}) nor a batch summary ({SUMMARY_SCHEMA})")


def _height(report: dict) -> float:
    h = (report.get("mesh") or {}).get("height")
    try:
        h = float(h)
    except (TypeError, ValueError):
        h = float("nan")
    return h if math.isfinite(h) and h > 0 else 1.0


def diff_reports(base: dict, new: dict, tol: float = 0.01, scan: str | None = None) -> list[Change]:
    """Joint moves over tol x height, joints added/removed, matched set changes."""
    changes: list[Change] = []
    height = _height(base)
    prefix = f"{scan}: " if scan else ""
    bj = {j["name"]: j for j in base.get("joints") or []}
    nj = {j["name"]: j for j in new.get("joints") or []}
    for name in bj:
        if name not in nj:
            changes.append(Change("joint_removed", f"{prefix}joint {name} removed", scan, name))
    for name in nj:
        if name not in bj:
            changes.append(Change("joint_added", f"{prefix}joint {name} added", scan, name))
    for name, b in bj.items():
        n = nj.get(name)
        if n is None:
            continue
        try:
            d = math.dist([float(x) for x in b["position"]], [float(x) for x in n["position"]]) / height
        except (KeyError, TypeError, ValueError):
            d = float("inf")
        if not d <= tol:
            changes.append(Change("joint_moved", f"{prefix}joint {name} moved by {d:.4f} of body height ({100 * d:.2f}%, tol {100 * tol:.2f}%)",
                                  scan, name, d))
        bm, nm = bool(b.get("matched")), bool(n.get("matched"))
        if bm and not nm:
            why = n.get("reason") or "no reason given"
            changes.append(Change("joint_unmatched", f"{prefix}joint {name} newly unmatched ({why})", scan, name))
        elif nm and not bm:
            changes.append(Change("joint_matched", f"{prefix}joint {name} newly matched", scan, name))
    return changes


def _report_of(loaded: Loaded, entry: dict) -> dict | None:
    rel = entry.get("report")
    if not rel:
        return None
    try:
        return json.loads((loaded.folder / rel).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def diff_summaries(base: Loaded, new: Loaded, tol: float = 0.01) -> list[Change]:
    """Scans added/removed, status changes, and the report diff of every scan ok in both."""
    changes: list[Change] = []
    bs = {s["path"]: s for s in base.data.get("scans") or []}
    ns = {s["path"]: s for s in new.data.get("scans") or []}
    for path in sorted(set(bs) | set(ns)):
        b, n = bs.get(path), ns.get(path)
        if n is None:
            changes.append(Change("scan_removed", f"scan {path} removed (was {b.get('status')})", path, base=b.get("status")))
            continue
        if b is None:
            changes.append(Change("scan_added", f"scan {path} added ({n.get('status')})", path, new=n.get("status")))
            continue
        if b.get("status") != n.get("status"):
            now = n.get("status")
            verb = "now failing" if now == "failed" else "now refused" if now == "refused" else f"now {now}"
            why = f": {n.get('reason')}" if n.get("reason") else ""
            changes.append(Change("status_changed", f"scan {path} {verb} (was {b.get('status')}){why}", path,
                                  base=b.get("status"), new=now))
            continue
        if b.get("status") == "ok" and (b.get("report") or n.get("report")):
            br, nr = _report_of(base, b), _report_of(new, n)
            if br is None or nr is None:
                side = "base" if br is None else "new"
                changes.append(Change("report_missing", f"scan {path}: {side} report unreadable or missing", path))
                continue
            changes.extend(diff_reports(br, nr, tol, scan=path))
    return changes


def diff_paths(base: str | os.PathLike, new: str | os.PathLike, tol: float = 0.01) -> list[Change]:
    """Diff two reports, two summaries or two output folders (InputError when unreadable or mixed)."""
    b, n = load_any(base), load_any(new)
    if b.kind != n.kind:
        raise InputError(str(new), f"cannot compare a {b.kind} ({b.path}) with a {n.kind}")
    if b.kind == "report":
        return diff_reports(b.data, n.data, tol)
    return diff_summaries(b, n, tol)


def changes_text(changes: list[Change], tol: float) -> str:
    if not changes:
        return f"equal within tolerance ({100 * tol:.2f}% of body height)\n"
    lines = [f"{len(changes)} change(s) (tolerance {100 * tol:.2f}% of body height):"]
    lines += [f"  {c.message}" for c in changes]
    return "\n".join(lines) + "\n"


def changes_json(changes: list[Change], tol: float) -> str:
    return json.dumps({"equal": not changes, "tol": tol, "changes": [asdict(c) for c in changes]}, indent=1, sort_keys=True) + "\n"
