"""report.html as a reader sees it: rendered by headless Chromium (Debian packages `chromium`,
`chromium-driver`; .ci/run installs them), a screenshot taken, and in the rendered page every
image loaded (naturalWidth > 0), no table wider than the window (1280 px) and the page without
a horizontal scroll, every link resolving (relative files exist, anchors exist in the page or
the linked file). The checks run as a script injected into a copy of the page, which writes
its findings into the DOM (`--dump-dom`); a page with one broken image, anchor, file link and
an overflowing table shows that each check can fail.

The first screen (1280 x 800 px) must hold the verdict: its heading, the sentence saying whether
the ROM is within tolerance and what limits it, and its whole table (README's quick report's and
that of the shipped quick baseline's FEM results, 18 rows).

The report is README's quick report, the page a user of the quick start opens (the session's
``quick_report`` fixture, tests/conftest.py, which README's and the quick baseline's tests also
read: the browser adds no report run of its own). Without a Chromium the tests are skipped with that reason, except in CI (CI=true): there a
missing browser fails.

Regenerate docs/report-screenshot.png from a report folder:

    python tests/test_report_browser.py gyroval-report docs/report-screenshot.png
"""

import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

WINDOW = (1280, 900)              # px: the checks' window (a laptop screen)
FIRST_SCREEN = (1280, 800)        # px: the first screen, which must hold the verdict
SCREENSHOT_WINDOW = (1280, 1500)  # px: the screenshot's (the first screen and a little more)
CHECK_ID = "gyroval-browser-check"
CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var W = document.documentElement.clientWidth;
  var ids = {};
  document.querySelectorAll('[id], a[name]').forEach(function (e) { ids[e.id || e.getAttribute('name')] = true; });
  var images = Array.prototype.map.call(document.images, function (im) {
    return {src: (im.getAttribute('src') || '').slice(0, 80), complete: im.complete, natural_width: im.naturalWidth};
  });
  var tables = Array.prototype.map.call(document.querySelectorAll('table'), function (t) {
    var r = t.getBoundingClientRect();
    return {left: r.left, right: r.right, scroll_width: t.scrollWidth, first_cell: (t.rows[0] && t.rows[0].cells[0]
            ? t.rows[0].cells[0].textContent.slice(0, 40) : '')};
  });
  var links = Array.prototype.map.call(document.querySelectorAll('a[href]'), function (a) {
    var h = a.getAttribute('href');
    return {href: h, anchor_found: h.charAt(0) === '#' ? !!ids[decodeURIComponent(h.slice(1))] : null};
  });
  var verdict = null;
  document.querySelectorAll('h2').forEach(function (h) {
    if (h.textContent.trim() !== 'Verdict' || verdict) return;
    var e = h.nextElementSibling, first = e, table = null;
    while (e && e.tagName !== 'H2') { if (e.tagName === 'TABLE') { table = e; break; } e = e.nextElementSibling; }
    verdict = {heading_top: h.getBoundingClientRect().top, summary: first ? first.textContent.slice(0, 400) : '',
               table_top: table ? table.getBoundingClientRect().top : null,
               table_bottom: table ? table.getBoundingClientRect().bottom : null,
               rows: table ? table.rows.length - 1 : 0};
  });
  var out = document.createElement('pre');
  out.id = '%s';
  out.textContent = JSON.stringify({viewport_width: W, page_width: document.documentElement.scrollWidth,
                                    images: images, tables: tables, links: links, verdict: verdict});
  document.body.appendChild(out);
});
</script>""" % CHECK_ID


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture   # a PATH look-up: per test, so that the users of the report join quick_report's group
def browser():
    path = chromium()
    if path is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI: no Chromium on PATH (.ci/run installs the Debian packages chromium, chromium-driver)")
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium chromium-driver)")
    return path


def run_chromium(browser: str, *args: str, timeout: float = 180) -> str:
    """stdout of one headless Chromium run (its own throw-away profile, no network services)."""
    with tempfile.TemporaryDirectory(prefix="gyroval-chromium-") as profile:
        r = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                            "--disable-background-networking", "--disable-component-update", "--disable-sync",
                            "--hide-scrollbars", f"--user-data-dir={profile}", *args],
                           capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"chromium exited {r.returncode}: {r.stderr[-2000:]}"
    return r.stdout


def findings(browser: str, page: Path, window: tuple[int, int] = WINDOW) -> dict:
    """The injected script's findings on ``page`` (a copy next to it carries the script) in a
    ``window`` (px) sized window."""
    text = page.read_text()
    assert "</body>" in text, page
    probe = page.with_name(f".{page.stem}-browser-check.html")
    probe.write_text(text.replace("</body>", CHECK_SCRIPT + "\n</body>", 1))
    try:
        dom = run_chromium(browser, f"--window-size={window[0]},{window[1]}", "--virtual-time-budget=10000",
                           "--dump-dom", probe.as_uri())
    finally:
        probe.unlink()
    m = re.search(rf'<pre id="{CHECK_ID}">(.*?)</pre>', dom, re.S)
    assert m, "the check script did not run (no findings in the dumped DOM)"
    return json.loads(html.unescape(m.group(1)))


def problems(found: dict, page: Path) -> list[str]:
    """Every broken image, overflowing table and unresolved link, one line each."""
    out = []
    width = found["viewport_width"]
    assert width > 0.9 * WINDOW[0], found["viewport_width"]
    for im in found["images"]:
        if not (im["complete"] and im["natural_width"] > 0):
            out.append(f"image not loaded: {im['src']}")
    for i, t in enumerate(found["tables"]):
        if t["left"] < 0 or t["right"] > width + 0.5 or t["scroll_width"] > width:
            out.append(f"table {i + 1} ({t['first_cell']!r}) overflows the {width} px page: "
                       f"{t['left']:.0f}..{t['right']:.0f} px")
    if found["page_width"] > width:
        out.append(f"the page scrolls sideways: {found['page_width']} px wide in a {width} px window")
    for link in found["links"]:
        href = link["href"]
        parts = urlsplit(href)
        if href.startswith("#"):
            if not link["anchor_found"]:
                out.append(f"anchor not in the page: {href}")
        elif parts.scheme in ("http", "https", "mailto"):
            continue  # external: not fetched (the tests run offline)
        elif parts.scheme in ("", "file"):
            target = (page.parent / unquote(parts.path)).resolve()
            if not target.exists():
                out.append(f"link to a missing file: {href}")
            elif parts.fragment and target.suffix in (".html", ".htm"):
                anchor = re.escape(unquote(parts.fragment))
                if not re.search(rf'(id|name)="{anchor}"', target.read_text(errors="replace")):
                    out.append(f"anchor not in {target.name}: {href}")
        else:
            out.append(f"link of an unknown kind: {href}")
    return out


@pytest.fixture
def report(quick_report):
    """README's quick report's report.html (tests/conftest.py's session fixture)."""
    _, r, out = quick_report
    assert r.returncode == 0, r.stderr[-3000:]
    return out / "report.html"


def test_the_checks_catch_a_broken_page(browser, tmp_path):
    # one of each fault, and one of each that is fine: each check can fail
    (tmp_path / "present.html").write_text('<html><body><h2 id="there">x</h2></body></html>')
    png = ("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==")
    page = tmp_path / "broken.html"
    page.write_text(f"""<!doctype html><html><head><meta charset="utf-8"></head><body><h1 id="top">t</h1>
<img src="data:image/png;base64,{png}"><img src="missing.png">
<table><tr><td>wide<div style="width:3000px"></div></td></tr></table><table><tr><td>narrow</td></tr></table>
<a href="#top">ok</a> <a href="#nowhere">bad</a> <a href="present.html">ok</a> <a href="present.html#there">ok</a>
<a href="present.html#gone">bad</a> <a href="absent.csv">bad</a> <a href="https://example.org/">external</a>
</body></html>""")
    found = problems(findings(browser, page), page)
    wide = [f for f in found if f.startswith("table ")]
    sideways = [f for f in found if f.startswith("the page scrolls sideways")]
    assert len(wide) == 1 and wide[0].startswith("table 1 ('wide') overflows"), found
    assert len(sideways) == 1, found
    assert sorted(set(found) - set(wide) - set(sideways)) == sorted([
        "image not loaded: missing.png", "anchor not in the page: #nowhere",
        "anchor not in present.html: present.html#gone", "link to a missing file: absent.csv"]), found


def test_report_renders_images_tables_and_links(browser, report):
    found = findings(browser, report)
    assert len(found["images"]) == report.read_text().count("<img ") >= 3   # the report's figures
    assert len(found["tables"]) == report.read_text().count("<table>") >= 5
    assert all(im["natural_width"] >= 300 for im in found["images"]), found["images"]   # figures, not icons
    assert problems(found, report) == []


def _in_first_screen(found: dict) -> None:
    v = found["verdict"]
    assert v is not None, "no 'Verdict' heading in the page"
    assert v["rows"] >= 5 and v["table_top"] is not None, v
    assert 0 <= v["heading_top"] < v["table_top"] < v["table_bottom"] <= FIRST_SCREEN[1], v
    # the answer in words: within tolerance or not, and what limits the ROM
    assert re.search(r"(Not within|Within) tolerance", v["summary"]) and "limit" in v["summary"], v["summary"]


def test_the_verdict_is_the_first_screen(browser, report):
    # README's quick report: its verdict table ends inside the first 1280 x 800 screen
    _in_first_screen(findings(browser, report, FIRST_SCREEN))


def test_a_full_verdict_fits_the_first_screen(browser, tmp_path):
    # the verdict of the shipped quick baseline's FEM results (2 drive levels, both branches, 2 folds:
    # 18 rows) under the report's own head, rendered as the report renders it
    from gyroval.rom.params import DeviceParams
    from gyroval.validation.models import model_for
    from gyroval.validation.report.page import render_head, render_html
    from gyroval.validation.report.verdict import report_verdict

    base = json.loads((Path(__file__).resolve().parents[1] / "validation/baselines/quick.json").read_text())
    ref, params = base["reference"], DeviceParams.from_dict(base["device"])
    frc = {"checks": ref["frc_checks"], "folds": ref["fem_folds"],
           "rom_linear_drive_hz": model_for("rom", params.device).frequencies(params.operating).drive_hz}
    verdict = report_verdict(base, ref["linear"], ref["static"], ref["mesh"], frc)
    assert len(verdict["rows"]) >= 15
    page = tmp_path / "head.html"
    page.write_text(render_html("\n".join(render_head(base, "built-in Table 1", verdict)) + "\n", {}))
    found = findings(browser, page, FIRST_SCREEN)
    _in_first_screen(found)
    assert problems(found, page) == []


def test_report_screenshot_shows_the_page(browser, report, tmp_path):
    import matplotlib.image as mpimg

    shot = tmp_path / "report.png"
    run_chromium(browser, f"--window-size={SCREENSHOT_WINDOW[0]},{SCREENSHOT_WINDOW[1]}", "--virtual-time-budget=10000",
                 f"--screenshot={shot}", report.as_uri())
    img = mpimg.imread(shot)
    assert img.shape[:2] == (SCREENSHOT_WINDOW[1], SCREENSHOT_WINDOW[0]), img.shape
    grey = img[..., :3].mean(axis=2)
    # a rendered page, not a blank or an error page: a white background with dark text (the quick
    # report's first 1500 px: 90 % white, 4.8 % dark pixels; text in 57 % / 86 % of the rows of the upper /
    # lower half) in rows over most of the height
    white, dark = (grey > 0.95).mean(), (grey < 0.5).mean()
    assert 0.5 < white < 0.99 and dark > 0.005, (white, dark)
    rows_with_text = (grey < 0.5).any(axis=1)
    assert rows_with_text[: SCREENSHOT_WINDOW[1] // 2].mean() > 0.1 and rows_with_text[SCREENSHOT_WINDOW[1] // 2:].mean() > 0.1


if __name__ == "__main__":
    # python tests/test_report_browser.py REPORT_DIR OUT.png: the README's screenshot of REPORT_DIR/report.html
    src, dst = Path(sys.argv[1]) / "report.html", Path(sys.argv[2]).resolve()
    exe = chromium()
    if exe is None:
        sys.exit("no Chromium on PATH")
    run_chromium(exe, f"--window-size={SCREENSHOT_WINDOW[0]},{SCREENSHOT_WINDOW[1]}", "--virtual-time-budget=10000",
                 f"--screenshot={dst}", src.resolve().as_uri())
    from PIL import Image  # matplotlib's own dependency

    # a 64-colour palette: text, table rules and figure curves unchanged to the eye, ~1/3 of the bytes
    Image.open(dst).convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(dst, optimize=True)
    print(f"wrote {dst} ({dst.stat().st_size} bytes)")
