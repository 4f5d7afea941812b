#!/usr/bin/env python3
"""Loads each dzlab report.html in headless Chromium and checks the rendered DOM.

Usage: check_html.py --shots DIR REPORT.html [REPORT.html ...]

For every report, one Chromium run (--dump-dom after the page's script ran, and a screenshot
into DIR) and these checks on the DOM it dumps:
  - the page's script ran (<html data-ready="1">) and recorded no error (no data-errors
    attribute: uncaught errors, rejections and console.error land there), and Chromium's log
    (--enable-logging=stderr) has no "Uncaught" console message;
  - the claims table has one row per claim of the report.json beside it, with its verdict
    (holds / fails) — for folders that have a report.json with claims;
  - every figure.plot holds an SVG with drawn data: a <polyline> with at least two points or a
    <path> with a non-empty d (or, for scatter plots, <circle> marks); at least one plot when
    the folder has SVG files;
  - every figure.poses (arm animation) was built by the script: its SVG has one polyline.arm per
    arm with non-empty points, and data-frames >= 2.
Python standard library only. Exit status 1 with a line per failure.
"""

import argparse
import concurrent.futures
import json
import os
import re
import shutil
import subprocess
import sys
import time
from html.parser import HTMLParser


class Dom(HTMLParser):
    """Collects what the checks need from the dumped DOM."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.html_attrs = {}
        self.claims = []  # (id, verdict)
        self.plots = []  # dicts: src, polylines, paths, circles
        self.poses = []  # dicts: frames, arms (points lengths)
        self._fig = None  # current figure dict
        self._fig_kind = None
        self._depth = 0  # figure nesting depth (figures do not nest, but be safe)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "html":
            self.html_attrs = a
        elif tag == "tr" and "data-claim" in a:
            self.claims.append((a["data-claim"], a.get("data-verdict", "")))
        elif tag == "figure":
            cls = (a.get("class") or "").split()
            if "plot" in cls:
                self._fig, self._fig_kind = {"src": a.get("data-src", "?"), "polylines": 0, "paths": 0, "circles": 0}, "plot"
                self.plots.append(self._fig)
            elif "poses" in cls:
                self._fig, self._fig_kind = {"id": a.get("id", "?"), "frames": a.get("data-frames"), "arms": []}, "poses"
                self.poses.append(self._fig)
        elif self._fig is not None:
            self._mark(tag, a)

    def handle_startendtag(self, tag, attrs):
        if self._fig is not None:
            self._mark(tag, dict(attrs))

    def _mark(self, tag, a):
        f = self._fig
        if self._fig_kind == "plot":
            if tag == "polyline" and len(re.findall(r"[-\d.eE]+\s*,\s*[-\d.eE]+", a.get("points") or "")) >= 2:
                f["polylines"] += 1
            elif tag == "path" and (a.get("d") or "").strip():
                f["paths"] += 1
            elif tag == "circle":
                f["circles"] += 1
        elif self._fig_kind == "poses" and tag == "polyline" and "arm" in (a.get("class") or "").split():
            f["arms"].append(len(re.findall(r"[-\d.]+,[-\d.]+", a.get("points") or "")))

    def handle_endtag(self, tag):
        if tag == "figure":
            self._fig, self._fig_kind = None, None


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    sys.exit("check_html: no chromium on PATH (apt-get install chromium)")


def check(browser, report, shots):
    report = os.path.abspath(report)
    folder = os.path.dirname(report)
    name = os.path.basename(folder) or "report"
    shot = os.path.join(shots, name + ".png")
    cmd = [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--mute-audio",
        "--disable-extensions", "--disable-background-networking", "--window-size=1280,2400",
        "--enable-logging=stderr", "--v=0",
        "--screenshot=" + shot, "--dump-dom", "file://" + report,
    ]
    start = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    secs = time.monotonic() - start
    errors = []
    if p.returncode != 0:
        errors.append(f"chromium exited {p.returncode}: {p.stderr.strip()[-400:]}")
    dom = Dom()
    dom.feed(p.stdout)
    if dom.html_attrs.get("data-ready") != "1":
        errors.append("the page's script did not finish (no data-ready=\"1\" on <html>)")
    if "data-errors" in dom.html_attrs:
        errors.append("script errors: " + dom.html_attrs["data-errors"])
    for line in p.stderr.splitlines():
        if "CONSOLE" in line and ("Uncaught" in line or "rror" in line):
            errors.append("console: " + line.strip())
    if not os.path.exists(shot) or os.path.getsize(shot) == 0:
        errors.append("no screenshot written")

    rj = os.path.join(folder, "report.json")
    want = []
    if os.path.exists(rj):
        with open(rj, encoding="utf-8") as f:
            want = json.load(f).get("claims") or []
    if want:
        want_rows = [(c["id"], "holds" if c["holds"] else "fails") for c in want]
        if dom.claims != want_rows:
            missing = [w for w in want_rows if w not in dom.claims]
            extra = [c for c in dom.claims if c not in want_rows]
            errors.append(f"claims rows differ from report.json: missing {missing}, unexpected {extra}")

    svgs = sum(1 for _, _, files in os.walk(folder) for x in files if x.endswith(".svg"))
    if svgs and not dom.plots:
        errors.append(f"no plot drawn (the folder has {svgs} SVG files)")
    for fig in dom.plots:
        if fig["polylines"] + fig["paths"] + fig["circles"] == 0:
            errors.append(f"plot {fig['src']}: nothing drawn (no polyline with points, path or circle)")
    for fig in dom.poses:
        if not fig["frames"] or int(fig["frames"]) < 2:
            errors.append(f"poses {fig['id']}: data-frames = {fig['frames']}")
        if not fig["arms"] or min(fig["arms"]) < 2:
            errors.append(f"poses {fig['id']}: arms not drawn (points per arm {fig['arms']})")

    drawn = sum(1 for f in dom.plots if f["polylines"] + f["paths"] + f["circles"])
    print(
        f"{os.path.relpath(report)}: {len(dom.claims)} claims rows, {drawn}/{len(dom.plots)} plots drawn, "
        f"{len(dom.poses)} pose animations ({sum(len(f['arms']) for f in dom.poses)} arms), "
        f"screenshot {os.path.relpath(shot)}, {secs:.1f} s"
    )
    return [f"{os.path.relpath(report)}: {e}" for e in errors]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shots", required=True, help="folder for the screenshots")
    ap.add_argument("reports", nargs="+")
    args = ap.parse_args()
    os.makedirs(args.shots, exist_ok=True)
    browser = chromium()
    failures = [f"{r}: missing" for r in args.reports if not os.path.exists(r)]
    present = [r for r in args.reports if os.path.exists(r)]
    # Two at a time: Chromium's start-up dominates and the CI machine has 2 cores.
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        for errs in pool.map(lambda r: check(browser, r, args.shots), present):
            failures.extend(errs)
    for f in failures:
        print("FAIL " + f, file=sys.stderr)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
