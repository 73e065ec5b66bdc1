"""Resuming a batch: each scan's stamp records its status, outputs and settings; a stamp newer
than the scan's inputs, made with the same settings and whose outputs all exist, is its result."""
from __future__ import annotations

import json
import os
from pathlib import Path

from lazyrig.atomic import write_text_atomic
from lazyrig.batch.scan import STATUSES, ScanJob, ScanResult

STAMP_NAME = ".lazyrig_scan.json"


def _stamp_path(job: ScanJob) -> Path:
    """Where a scan's stamp lives."""
    return Path(job.out_dir) / STAMP_NAME


def _input_mtime(job: ScanJob) -> float:
    """The newest modification time of a scan's inputs."""
    paths = [job.mesh, job.motion] + ([job.amc] if job.amc else []) + ([job.script] if job.script else [])
    return max(os.stat(p).st_mtime for p in paths if os.path.exists(p))


def previous_result(job: ScanJob, out_root: Path) -> ScanResult | None:
    """The stamped result of an earlier run when it is still valid, else None."""
    stamp = _stamp_path(job)
    try:
        data = json.loads(stamp.read_text())
        if data.get("settings") != job.settings() or stamp.stat().st_mtime <= _input_mtime(job):
            return None
        outputs = list(data.get("outputs") or [])
        if any(not (out_root / o).exists() for o in outputs):
            return None
        if data.get("report") and not (out_root / data["report"]).exists():
            return None
        if data.get("status") not in STATUSES:
            return None
        return ScanResult(job.rel, data["status"], data.get("reason"), data.get("report"), outputs, skipped=True,
                          seconds=float(data.get("seconds") or 0.0), confidence=data.get("confidence"),
                          unmatched=data.get("unmatched"))
    except (OSError, ValueError, TypeError, AttributeError):
        return None


def write_stamp(job: ScanJob, result: ScanResult) -> None:
    """Record a scan's result beside its outputs (atomically)."""
    Path(job.out_dir).mkdir(parents=True, exist_ok=True)
    data = {"scan": job.rel, "status": result.status, "reason": result.reason, "report": result.report,
            "outputs": result.outputs, "settings": job.settings(), "seconds": round(result.seconds, 2),
            "confidence": result.confidence, "unmatched": result.unmatched}
    write_text_atomic(_stamp_path(job), json.dumps(data, indent=1, sort_keys=True) + "\n")
