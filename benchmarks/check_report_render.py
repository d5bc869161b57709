"""Render a ``report.html`` in headless Chromium and check that no number cell wraps.

A table cell "wraps" when its text is laid out on more than one line. The script loads a
copy of the report with a small measuring script appended, asks Chromium for the DOM after
layout (``--dump-dom``), and reads back every wrapped cell; it also stores a screenshot of
the top of the report. Exit code 0: no wrapped cell; 1: some wrapped (listed); 2: no Chromium.

    apt-get install -y chromium     # Debian
    .venv/bin/python benchmarks/check_report_render.py demo-results/report.html \\
        --screenshot docs/figures/demo_report_1400px.png
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--no-first-run",
    "--hide-scrollbars",
)

# Counts the line boxes of each cell's text (a Range's client rects, one per line fragment,
# grouped by their top edge) and writes the wrapped ones into a <pre> as JSON.
MEASURE = """
<script>
(function () {
  const wrapped = [];
  let cells = 0;
  document.querySelectorAll("td").forEach(function (td) {
    cells += 1;
    const range = document.createRange();
    range.selectNodeContents(td);
    const tops = new Set();
    for (const r of range.getClientRects()) {
      if (r.width > 0 && r.height > 0) { tops.add(Math.round(r.top)); }
    }
    if (tops.size > 1) {
      const table = td.closest("table");
      const heading = table ? table.closest("div").previousElementSibling : null;
      wrapped.push({text: td.textContent, lines: tops.size,
                    near: heading ? heading.textContent.slice(0, 80) : ""});
    }
  });
  const pre = document.createElement("pre");
  pre.id = "wrapcheck";
  pre.textContent = JSON.stringify({cells: cells, width: window.innerWidth, wrapped: wrapped});
  document.body.appendChild(pre);
})();
</script>
"""


def find_chromium(explicit: str | None) -> str | None:
    if explicit:
        return explicit
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def measure(chromium: str, report: Path, width: int, height: int) -> dict[str, object]:
    html = report.read_text(encoding="utf-8").replace("</body>", MEASURE + "</body>", 1)
    with tempfile.TemporaryDirectory(prefix="crosslight-render-") as tmp:
        page = Path(tmp) / "report.html"
        page.write_text(html, encoding="utf-8")
        proc = subprocess.run(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={tmp}/profile",
                f"--window-size={width},{height}",
                "--virtual-time-budget=5000",
                "--dump-dom",
                page.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
            check=False,
        )
    match = re.search(r'<pre id="wrapcheck">(.*?)</pre>', proc.stdout, flags=re.S)
    if match is None:
        raise RuntimeError(f"Chromium gave no measurement (exit {proc.returncode}): {proc.stderr}")
    text = match.group(1).replace("&quot;", '"').replace("&lt;", "<").replace("&gt;", ">")
    result: dict[str, object] = json.loads(text.replace("&amp;", "&"))
    return result


def screenshot(chromium: str, report: Path, out: Path, width: int, height: int) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crosslight-render-") as tmp:
        subprocess.run(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={tmp}/profile",
                f"--window-size={width},{height}",
                f"--screenshot={out.absolute()}",
                report.absolute().as_uri(),
            ],
            capture_output=True,
            timeout=180,
            check=True,
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path, help="report.html to check")
    parser.add_argument("--width", type=int, default=1400, help="window width, px")
    parser.add_argument("--height", type=int, default=2600, help="screenshot height, px")
    parser.add_argument("--screenshot", type=Path, help="write a PNG of the top of the report")
    parser.add_argument("--chromium", help="Chromium binary (default: found on PATH)")
    args = parser.parse_args()
    chromium = find_chromium(args.chromium)
    if chromium is None:
        print("error: no Chromium found: apt-get install -y chromium", file=sys.stderr)
        return 2
    if not args.report.is_file():
        print(f"error: {args.report} not found", file=sys.stderr)
        return 2
    result = measure(chromium, args.report, args.width, args.height)
    wrapped = result["wrapped"]
    assert isinstance(wrapped, list)
    print(f"{result['cells']} table cells at {result['width']} px: {len(wrapped)} wrapped")
    for cell in wrapped:
        print(f"  wrapped ({cell['lines']} lines) near {cell['near']!r}: {cell['text']!r}")
    if args.screenshot is not None:
        screenshot(chromium, args.report, args.screenshot, args.width, args.height)
        print(f"screenshot: {args.screenshot}")
    return 1 if wrapped else 0


if __name__ == "__main__":
    sys.exit(main())
