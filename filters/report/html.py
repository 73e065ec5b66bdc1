"""The review page of a batch: a static index.html beside summary.json, no network at view time.

One card per scan (status, reason, per-joint confidence, unmatched joints, the rig PNG, a
three.js viewer that plays the GLB when the card is opened), filters by status and by low
confidence, and, given a second batch folder, the diff table of `lazyrig report diff`. The
cards are rendered here, every user string (scan names, reasons, joint names) through
`html.escape`, so a hostile file name is text; the page script only reads data attributes and
sets textContent. three.js is vendored (filters/report/assets/three, MIT) and copied to
OUT/_review/. Cards and filters work from file://; browsers load ES modules and the GLB only
over HTTP, so the viewer needs the folder served (any static server).
"""
from __future__ import annotations

import html
import json
import shutil
from pathlib import Path
from urllib.parse import quote

from lazyrig.atomic import write_text_atomic
from lazyrig.errors import InputError
from lazyrig.fit.thresholds import FIT_THRESHOLDS
from lazyrig.report.diff import Change, diff_paths, load_any

ASSETS = Path(__file__).resolve().parent / "assets"
ASSET_DIR = "_review"  # beside index.html
PAGE_NAME = "index.html"
LOW_SCAN_MEAN = 0.55  # default of the page's low-confidence filter: a scan whose mean joint confidence is below
STATUS_ORDER = ("ok", "refused", "failed")


def esc(text) -> str:
    """Text safe in HTML content and quoted attributes."""
    return html.escape("" if text is None else str(text), quote=True)


def url(rel: str) -> str:
    """A relative URL for a path under OUT (each segment percent-encoded)."""
    return "/".join(quote(part, safe="") for part in rel.split("/"))


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _fmt(x, digits: int = 2) -> str:
    return f"{x:.{digits}f}" if isinstance(x, (int, float)) and not isinstance(x, bool) else "-"


def _joint_rows(report: dict | None) -> str:
    """Per-joint rows: name, matched, confidence (bar), reason when unmatched."""
    if not report:
        return ""
    rows = []
    for j in report.get("joints") or []:
        conf = j.get("confidence")
        c = float(conf) if isinstance(conf, (int, float)) else 0.0
        weak = " weak" if c < FIT_THRESHOLDS.low_confidence else ""
        matched = "yes" if j.get("matched") else "no"
        rows.append(f'<tr class="joint{weak}"><td>{esc(j.get("name"))}</td><td>{matched}</td>'
                    f'<td><span class="bar" style="width:{max(0.0, min(c, 1.0)) * 60:.0f}px"></span> {_fmt(conf)}</td>'
                    f'<td>{esc(j.get("reason") or "")}</td></tr>')
    if not rows:
        return ""
    return ('<table class="joints"><thead><tr><th>joint</th><th>matched</th><th>confidence</th><th>reason</th></tr>'
            '</thead><tbody>' + "".join(rows) + "</tbody></table>")


def _card(folder: Path, scan: dict) -> str:
    """One scan's card (a <details>; opening it starts the viewer)."""
    status = scan.get("status") if scan.get("status") in STATUS_ORDER else "failed"
    conf = scan.get("confidence") or {}
    mean = conf.get("mean") if isinstance(conf.get("mean"), (int, float)) else None
    report = _read_json(folder / scan["report"]) if scan.get("report") else None
    outputs = [o for o in scan.get("outputs") or [] if isinstance(o, str)]
    glb = next((o for o in outputs if o.lower().endswith(".glb")), None)
    png = next((o for o in outputs if o.lower().endswith(".png")), None)
    unmatched = scan.get("unmatched")
    facts = [f'<span class="status {status}">{status}</span>']
    if mean is not None:
        facts.append(f"mean confidence {_fmt(mean)}, min {_fmt(conf.get('min'))}, {esc(conf.get('low'))} weak")
    if isinstance(unmatched, int):
        facts.append(f"{unmatched} unmatched")
    if isinstance(scan.get("seconds"), (int, float)):
        facts.append(f"{scan['seconds']:.1f} s")
    body = []
    if scan.get("reason"):
        body.append(f'<p class="reason">{esc(scan["reason"])}</p>')
    media = []
    if png:
        media.append(f'<img class="rig" alt="rig of {esc(scan.get("path"))}" src="{esc(url(png))}">')
    if glb:
        media.append('<div class="viewer"><p class="note">opening...</p></div>')
    if media:
        body.append('<div class="media">' + "".join(media) + "</div>")
    body.append(_joint_rows(report))
    attrs = (f'data-status="{status}" data-mean="{"" if mean is None else mean}" '
             f'data-glb="{esc(url(glb)) if glb else ""}" data-scan="{esc(scan.get("path"))}"')
    return (f'<details class="card" {attrs}><summary><span class="name">{esc(scan.get("path"))}</span> '
            f'{" &middot; ".join(facts)}</summary>{"".join(body)}</details>')


def _diff_table(changes: list[Change], base: str, tol: float) -> str:
    """The diff view: one row per change, moved joints with their distance."""
    head = (f'<section id="diff"><h2>Diff against {esc(base)} (tol {100 * tol:.2f}% of height): '
            f'{len(changes)} change(s)</h2>')
    if not changes:
        return head + "<p>no changes</p></section>"
    rows = "".join(f'<tr class="{esc(c.kind)}"><td>{esc(c.scan)}</td><td>{esc(c.kind)}</td><td>{esc(c.joint or "")}</td>'
                   f'<td>{"" if c.moved is None else f"{100 * c.moved:.2f}%"}</td><td>{esc(c.message)}</td></tr>'
                   for c in changes)
    return (head + '<table class="diff"><thead><tr><th>scan</th><th>change</th><th>joint</th><th>moved</th>'
            f'<th>message</th></tr></thead><tbody>{rows}</tbody></table></section>')


CSS = """
body { font: 14px system-ui, sans-serif; margin: 1em 2em; background: #fafafa; color: #222; }
header { position: sticky; top: 0; background: #fafafa; padding: .5em 0; border-bottom: 1px solid #ddd; z-index: 1; }
.card { background: #fff; border: 1px solid #ccc; border-radius: 6px; margin: .5em 0; padding: .4em .8em; }
.card summary { cursor: pointer; }
.card .name { font-weight: 600; font-family: monospace; }
.status { padding: 0 .4em; border-radius: 3px; color: #fff; }
.status.ok { background: #2a7d2a; } .status.refused { background: #b07a00; } .status.failed { background: #b02a2a; }
.reason { font-family: monospace; white-space: pre-wrap; }
.media { display: flex; gap: 1em; align-items: flex-start; flex-wrap: wrap; }
.rig { max-width: 420px; border: 1px solid #ddd; }
.viewer { width: 360px; height: 360px; background: #eef; position: relative; }
.viewer canvas { display: block; }
table { border-collapse: collapse; margin: .5em 0; } td, th { border-bottom: 1px solid #eee; padding: 1px 8px; text-align: left; }
tr.weak td { color: #b02a2a; } .bar { display: inline-block; height: 8px; background: #4a7; }
.hidden { display: none; }
"""

FILTER_JS = """
(function () {
  function apply() {
    var show = {};
    document.querySelectorAll('input.status-filter').forEach(function (b) { show[b.value] = b.checked; });
    var low = document.getElementById('low-only').checked;
    var thr = parseFloat(document.getElementById('low-thr').value);
    var shown = 0;
    document.querySelectorAll('details.card').forEach(function (c) {
      var mean = c.dataset.mean === '' ? NaN : parseFloat(c.dataset.mean);
      var ok = show[c.dataset.status] && (!low || (mean < thr));
      c.classList.toggle('hidden', !ok);
      shown += ok ? 1 : 0;
    });
    document.getElementById('shown').textContent = String(shown);
  }
  document.querySelectorAll('header input').forEach(function (i) { i.addEventListener('input', apply); });
  apply();
  setTimeout(function () {
    if (!window.lazyrigReview) {
      document.querySelectorAll('.viewer .note').forEach(function (n) {
        n.textContent = 'the 3D viewer needs this folder served over HTTP (e.g. python3 -m http.server -d OUT)';
      });
    }
  }, 3000);
})();
"""


def page_html(folder: Path, summary: dict, diff: str = "") -> str:
    """The whole index.html text."""
    scans = [s for s in summary.get("scans") or [] if isinstance(s, dict) and isinstance(s.get("path"), str)]
    counts = {k: sum(s.get("status") == k for s in scans) for k in STATUS_ORDER}
    boxes = "".join(f'<label><input type="checkbox" class="status-filter" value="{k}" checked> {k} ({counts[k]})</label> '
                    for k in STATUS_ORDER)
    imports = json.dumps({"imports": {"three": f"./{ASSET_DIR}/three/build/three.module.js",
                                      "three/addons/": f"./{ASSET_DIR}/three/examples/jsm/"}})
    interrupted = '<p class="reason">this batch was interrupted: only finished scans are listed</p>' \
        if summary.get("interrupted") else ""
    return f"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>lazyrig batch review: {esc(summary.get('scans_dir'))}</title>
<style>{CSS}</style>
<script type="importmap">{imports}</script>
</head>
<body>
<header>
<h1>lazyrig batch: {len(scans)} scans</h1>
<p>scans <code>{esc(summary.get('scans_dir'))}</code>, motion <code>{esc(summary.get('motion'))}</code></p>
{interrupted}
<form onsubmit="return false">{boxes}
<label><input type="checkbox" id="low-only"> low confidence only: mean below
<input type="number" id="low-thr" value="{LOW_SCAN_MEAN}" step="0.05" min="0" max="1"></label>
&middot; showing <span id="shown">{len(scans)}</span></form>
</header>
{diff}
<main id="cards">
{''.join(_card(folder, s) for s in scans)}
</main>
<script>{FILTER_JS}</script>
<script type="module" src="./{ASSET_DIR}/viewer.js"></script>
</body>
</html>
"""


def copy_assets(folder: Path) -> None:
    """Vendored three.js and the viewer script into FOLDER/_review/ (replaced whole)."""
    dest = folder / ASSET_DIR
    tmp = folder / f".{ASSET_DIR}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(ASSETS, tmp)
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)


def write_review_page(folder, base=None, tol: float = 0.01) -> Path:
    """Write FOLDER/index.html (+ _review/ assets) from FOLDER/summary.json; with `base`, a diff
    table of base -> folder. Returns the page path."""
    root = Path(folder)
    loaded = load_any(root)
    if loaded.kind != "summary" or not root.is_dir():
        raise InputError(str(folder), "not a batch output folder (no summary.json)")
    if not tol >= 0:
        raise InputError(None, f"--tol must be >= 0 (got {tol})")
    diff = _diff_table(diff_paths(base, root, tol), str(base), tol) if base else ""
    copy_assets(root)
    page = root / PAGE_NAME
    write_text_atomic(page, page_html(root, loaded.data, diff))
    return page
