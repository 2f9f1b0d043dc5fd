"""Screenshots of report.html's screens as a reader meets them (1280 px wide, 900 px tall), quantized to < 1 MB.

    mrdesign run pipelines/washer-case-study.toml
    python results/washer-case-study/make_screenshots.py out/washer-case-study/report.html results/washer-case-study

Headless Chromium lays the page out once to find where each section starts (a probe script in a copy of the page
writes the offsets into the DOM, read back with --dump-dom), then takes one tall screenshot; each screen is the
900 px from its section's top (the first from the page's top). Needs chromium and Pillow; Chromium is found and
flagged as the report tests run it (tests/browser_support.py, the one source of both).
"""

import re
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
from browser_support import CHROMIUM, CHROMIUM_FLAGS  # noqa: E402

SCREENS = {  # file -> the section whose top starts the screen (None: the page's top)
    "report-screenshot.png": None,
    "report-datasheet.png": "datasheet",
    "report-targets.png": "targets",
    "report-time-histories.png": "time-histories",
    "report-warnings.png": "warnings",
    "report-fit.png": "stage-fit",
}
PROBE = """<script>window.addEventListener('load', function () {
  var out = document.createElement('pre'); out.id = 'probe'; var lines = [];
  document.querySelectorAll('section[id], h3[id]').forEach(function (s) {
    lines.push('top ' + s.id + ' ' + Math.round(s.getBoundingClientRect().top + window.scrollY)); });
  lines.push('height ' + document.documentElement.scrollHeight);
  out.textContent = '\\n' + lines.join('\\n') + '\\n'; document.body.appendChild(out); });</script>"""
FLAGS = [*CHROMIUM_FLAGS, "--hide-scrollbars"]


def main(report: Path, out: Path) -> None:
    chromium = CHROMIUM
    if chromium is None:
        sys.exit("make_screenshots.py: no chromium on the PATH (Debian: apt-get install -y chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        probe = tmp / "probe.html"
        probe.write_text(report.read_text().replace("</body>", PROBE + "</body>"))
        flags = FLAGS + [f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=10000"]
        dom = subprocess.run(
            [chromium, *flags, "--window-size=1280,900", "--dump-dom", probe.as_uri()],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        tops = {m[0]: int(m[1]) for m in re.findall(r"^top (\S+) (\d+)$", dom, re.M)}
        height = int(re.search(r"^height (\d+)$", dom, re.M).group(1))
        last = max(tops.get(s, 0) for s in SCREENS.values() if s) + 900
        tall = tmp / "tall.png"
        subprocess.run(
            [chromium, *flags, f"--window-size=1280,{min(height, last)}", f"--screenshot={tall}", report.as_uri()],
            capture_output=True,
            check=True,
        )
        page = Image.open(tall).convert("RGB")
        for name, section in SCREENS.items():
            top = 0 if section is None else max(0, tops[section] - 10)
            screen = page.crop((0, top, 1280, top + 900)).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
            screen.save(out / name, optimize=True)
            print(out / name, (out / name).stat().st_size, "bytes")


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve(), Path(sys.argv[2]))
