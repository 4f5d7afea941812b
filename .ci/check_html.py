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
    arm with non-empty points, and data-frames >= 2;
  - layout at a 1400 px wide window, every <details> opened: no element is wider than 1400 px,
    the page does not scroll sideways, and every text of a plot (tick labels, axis names,
    legends, titles) is rendered at 11 px or more (a measuring script is added to a copy of the page,
    which records what it finds on <html>; the copy is removed);
  - pan/zoom: every figure.plot has its handlers (data-zoom="1"); on the first plot of the page,
    dispatched pointer events drag a box (the viewBox shrinks to it), shift-drag (it pans) and a
    double-click (it is back where it started);
  - a Monte Carlo page (a folder with summary.json and montecarlo.csv): its failure rate, a
    histogram per metric (at least one) and a failure scatter per drawn parameter, each drawn;
  - a sweep page (a folder with sweep.csv) with runs that have no value in a per-joint column
    (never converged, non-finite) or that stopped early: the plot of each such column marks
    them, with the count in its legend ("no value: ... (N)", "run stopped early: ... (M)").
Python standard library only. Exit status 1 with a line per failure.
"""

import argparse
import concurrent.futures
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import threading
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
        self.failure_rate = None  # data-failed, data-draws of p.failure-rate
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
                self._fig, self._fig_kind = {
                    "src": a.get("data-src", "?"), "classes": cls, "polylines": 0, "paths": 0, "circles": 0, "text": [],
                }, "plot"
                self.plots.append(self._fig)
            elif "poses" in cls:
                self._fig, self._fig_kind = {"id": a.get("id", "?"), "frames": a.get("data-frames"), "arms": []}, "poses"
                self.poses.append(self._fig)
        elif tag == "p" and "failure-rate" in (a.get("class") or "").split():
            self.failure_rate = (a.get("data-failed"), a.get("data-draws"))
        elif self._fig is not None:
            self._mark(tag, a)

    def handle_data(self, data):
        if self._fig is not None and self._fig_kind == "plot":
            self._fig["text"].append(data)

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


# The layout limit: the window is this wide and no element may be wider.
WIDTH = 1400

# Added to a copy of the page (after its own script): opens every <details>, then records on
# <html> the elements wider than WIDTH (the outermost of each nest, at most 12) and the page's
# scroll width.
MEASURE = """<script>(function(){
var W=%d;document.querySelectorAll('details').forEach(function(d){d.open=true;});
function name(e){var s=e.tagName.toLowerCase();if(e.id){s+='#'+e.id;}
 var c=e.getAttribute('class');if(c){s+='.'+c.trim().split(/\\s+/).join('.');}
 var src=e.closest('[data-src]');if(src){s+=' in '+src.getAttribute('data-src');}return s;}
var wide=[],n=0;document.body.querySelectorAll('*').forEach(function(e){
 var w=e.getBoundingClientRect().width;if(w>W+0.5){n++;
  var p=e.parentElement;if(!p||p.getBoundingClientRect().width<=W+0.5){wide.push(name(e)+' '+Math.round(w)+' px');}}});
var r=document.documentElement;r.setAttribute('data-wide-count',n);r.setAttribute('data-wide',wide.slice(0,12).join(' | '));
r.setAttribute('data-scroll-width',Math.max(r.scrollWidth,document.body.scrollWidth));r.setAttribute('data-inner-width',window.innerWidth);
var minf=Infinity,at='';document.querySelectorAll('figure.plot svg text').forEach(function(t){
 var m=t.getScreenCTM(),txt=t.textContent.trim();if(!m||!txt){return;}
 var px=parseFloat(getComputedStyle(t).fontSize)*Math.hypot(m.a,m.b);
 if(px<minf){minf=px;var f=t.closest('[data-src]');at=(f?f.getAttribute('data-src'):'?')+': '+txt.slice(0,40);}});
if(minf<Infinity){r.setAttribute('data-min-font',minf.toFixed(2));r.setAttribute('data-min-font-at',at);}
var plots=document.querySelectorAll('figure.plot'),noz=0;plots.forEach(function(f){if(f.getAttribute('data-zoom')!=='1'){noz++;}});
r.setAttribute('data-zoomless',noz);r.setAttribute('data-plot-count',plots.length);
var f=plots[0],svg=f&&f.querySelector('svg');if(svg){
 svg.scrollIntoView();var b=svg.getBoundingClientRect(),home=svg.getAttribute('viewBox');
 function ev(t,x,y,sh){svg.dispatchEvent(new PointerEvent(t,{bubbles:true,clientX:b.left+x*b.width,clientY:b.top+y*b.height,button:0,pointerId:1,shiftKey:!!sh}));}
 ev('pointerdown',0.3,0.3);ev('pointermove',0.5,0.6);ev('pointerup',0.5,0.6);var zoomed=svg.getAttribute('viewBox');
 ev('pointerdown',0.5,0.5,true);ev('pointermove',0.6,0.5,true);ev('pointerup',0.6,0.5,true);var panned=svg.getAttribute('viewBox');
 svg.dispatchEvent(new MouseEvent('dblclick',{bubbles:true}));
 r.setAttribute('data-zoom-test',[home,zoomed,panned,svg.getAttribute('viewBox')].join('|'));}
})();</script>""" % WIDTH

# Least rendered size of a plot's text (tick labels, axis names, legends) at the WIDTH window.
MIN_FONT_PX = 11


def chromium_run(browser, url, shot):
    cmd = [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--mute-audio",
        "--disable-extensions", "--disable-background-networking", f"--window-size={WIDTH},2400",
        "--hide-scrollbars", "--enable-logging=stderr", "--v=0",
    ]
    if shot:
        cmd.append("--screenshot=" + shot)
    return subprocess.run(cmd + ["--dump-dom", url], capture_output=True, text=True, timeout=120)


def layout(browser, report):
    """Loads a copy of the page with MEASURE added; returns a list of errors."""
    with open(report, encoding="utf-8") as f:
        html = f.read()
    i = html.rfind("</body>")
    copy = os.path.join(os.path.dirname(report), f".check_html_layout_{os.getpid()}_{threading.get_ident()}.html")
    with open(copy, "w", encoding="utf-8") as f:
        f.write(html[:i] + MEASURE + html[i:])
    try:
        p = chromium_run(browser, "file://" + copy, None)
    finally:
        os.remove(copy)
    dom = Dom()
    dom.feed(p.stdout)
    a = dom.html_attrs
    if "data-wide-count" not in a:
        return [f"layout: the measuring script did not run (chromium exited {p.returncode})"]
    errors = []
    if int(a.get("data-inner-width") or 0) != WIDTH:
        errors.append(f"layout: the window is {a.get('data-inner-width')} px wide, not {WIDTH}")
    if int(a["data-wide-count"]):
        errors.append(f"layout: {a['data-wide-count']} elements wider than {WIDTH} px: {a.get('data-wide')}")
    if int(a.get("data-scroll-width") or 0) > WIDTH:
        errors.append(f"layout: the page scrolls sideways ({a['data-scroll-width']} px wide)")
    if int(a.get("data-zoomless") or 0):
        errors.append(f"zoom: {a['data-zoomless']} plots without the pan/zoom handlers (no data-zoom=\"1\")")
    if int(a.get("data-plot-count") or 0) and "data-zoom-test" not in a:
        errors.append("zoom: the first plot has no SVG to zoom")
    if "data-zoom-test" in a:
        home, zoomed, panned, back = [[float(x) for x in v.split()] for v in a["data-zoom-test"].split("|")]
        # A box over 20 % x 30 % of the plot: the viewBox shrinks to it; a pan moves it left; a
        # double-click puts it back.
        if not (zoomed[2] < 0.3 * home[2] and zoomed[3] < 0.4 * home[3]):
            errors.append(f"zoom: a dragged box did not zoom the first plot (viewBox {home} -> {zoomed})")
        elif not (panned[0] < zoomed[0] and panned[2:] == zoomed[2:]):
            errors.append(f"zoom: shift-drag did not pan the first plot ({zoomed} -> {panned})")
        if back != home:
            errors.append(f"zoom: double-click did not reset the first plot ({back} != {home})")
    if a.get("data-min-font") and float(a["data-min-font"]) < MIN_FONT_PX:
        errors.append(
            f"layout: plot text rendered at {a['data-min-font']} px (< {MIN_FONT_PX}): {a.get('data-min-font-at')}"
        )
    return errors


def montecarlo_checks(folder, dom):
    """The Monte Carlo page's parts; a list of errors."""
    errors = []
    with open(os.path.join(folder, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    if dom.failure_rate is None:
        errors.append("montecarlo: no failure rate (p.failure-rate)")
    hists = [f for f in dom.plots if "histogram" in f["classes"]]
    scatters = [f for f in dom.plots if "failure-scatter" in f["classes"]]
    metrics = [k for k, v in (summary.get("metrics") or {}).items() if (v or {}).get("count")]
    if not hists or len(hists) != len(metrics):
        errors.append(f"montecarlo: {len(hists)} histograms for {len(metrics)} metrics with values")
    dists = list((summary.get("distributions") or {}).keys())
    if not scatters or len(scatters) != len(dists):
        errors.append(f"montecarlo: {len(scatters)} failure scatters for {len(dists)} drawn parameters")
    for f in scatters:
        if not f["circles"]:
            errors.append(f"montecarlo: failure scatter {f['src']} has no marks")
    return errors


def sweep_checks(folder, dom):
    """A sweep's runs without a value or stopped early are marked on its plots; a list of errors."""
    with open(os.path.join(folder, "sweep.csv"), encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return []
    stems = {}
    for col in rows[0].keys():
        m = re.fullmatch(r"(.+)_(\d+)", col or "")
        if m:
            stems.setdefault(m.group(1), []).append(col)
    errors = []
    for stem, cols in stems.items():
        def finite(v):
            try:
                return math.isfinite(float(v))
            except ValueError:
                return False
        no_value = sum(1 for r in rows for c in cols if not finite(r[c]))
        stopped = sum(len(cols) for r in rows if r["termination"] != "completed")
        if not (no_value or stopped):
            continue
        src = "sweep_" + re.sub(r"[^A-Za-z0-9.]", "_", stem) + ".svg"
        fig = next((f for f in dom.plots if f["src"] == src), None)
        if fig is None:
            errors.append(f"sweep: no plot {src} though {no_value} cells have no value and {stopped} stopped early")
            continue
        text = " ".join(fig["text"])
        if "first " in text and " lines)" in text:
            continue  # a truncated plot shows the first lines' marks only
        for what, n in (("no value:", no_value), ("run stopped early:", stopped)):
            m = re.search(re.escape(what) + r"[^()]*\((\d+)\)", text)
            if n and (not m or int(m.group(1)) != n):
                errors.append(f"sweep: {src} should mark {n} runs as '{what}' ({m.group(0) if m else 'no legend entry'})")
    return errors


def check(browser, report, shots):
    report = os.path.abspath(report)
    folder = os.path.dirname(report)
    name = os.path.basename(folder) or "report"
    shot = os.path.join(shots, name + ".png")
    start = time.monotonic()
    p = chromium_run(browser, "file://" + report, shot)
    errors = []
    if p.returncode != 0:
        errors.append(f"chromium exited {p.returncode}: {p.stderr.strip()[-400:]}")
    dom = Dom()
    dom.feed(p.stdout)
    errors.extend(layout(browser, report))
    secs = time.monotonic() - start
    if os.path.exists(os.path.join(folder, "summary.json")) and os.path.exists(os.path.join(folder, "montecarlo.csv")):
        errors.extend(montecarlo_checks(folder, dom))
    if os.path.exists(os.path.join(folder, "sweep.csv")):
        errors.extend(sweep_checks(folder, dom))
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
