#!/usr/bin/env python3
"""The browser test of tools/viewer.html (issue 18): headless Chromium loads the viewer with
frames files this script writes, and the test checks what the page drew.

  test_viewer.py --chromium /usr/bin/chromium --viewer tools/viewer.html [--work DIR]

Chromium runs once, driven over the DevTools protocol on a pipe (browser.py); each case is a
navigation to file://.../viewer.html?csv=...&frame=...&play=0 (Chromium started with
--allow-file-access-from-files, so the page may read the CSV next to it). The page writes the
screen coordinates of every point it drew into <pre id="probe">; the test reads them and checks
the screenshot's pixels there. Standard library only. What each case proves: docs/viewer.md.
"""

import argparse
import json
import os
import random
import shutil
import sys
import tempfile
import time
import traceback
import urllib.parse

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import Browser, BrowserError  # noqa: E402

WIDTH, HEIGHT = 560, 420
READY = ("['ready','error','empty'].includes(document.documentElement.dataset.status) && "
         "document.getElementById('probe').textContent")
DEFAULT_COLOURS = ["#1f77b4", "#d62728", "#2ca02c"]
ERROR_RGB = (0xb0, 0x00, 0x20)
FRAMES, CHAINS, POINTS = 5, 3, 4


def motion_point(f, c, p):
    """Chain c, point p at frame f: chains side by side, rising by 0.5 a frame."""
    return (0.25 * c, -0.45 + 0.3 * p + 0.1 * f * (c - 1), 0.5 * f + 0.15 * c)


def motion_rows():
    return [(f, c, p) + motion_point(f, c, p)
            for f in range(FRAMES) for c in range(CHAINS) for p in range(POINTS)]


def csv_text(rows, header="frame,chain,point,x,y,z", newline="\n"):
    lines = [header] + [",".join(str(v) for v in r) for r in rows]
    return newline.join(lines) + newline


def hex_rgb(h):
    return tuple(int(h[i:i + 2], 16) for i in (1, 3, 5))


class Checks:
    def __init__(self):
        self.failures, self.passed = [], 0

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
            print("FAIL:", what, flush=True)
        return ok


def colour_near(img, x, y, rgb, radius=6, tol=40):
    """Whether a pixel within `radius` of (x, y) has colour rgb (each channel within tol)."""
    cx, cy = int(round(x)), int(round(y))
    for yy in range(max(0, cy - radius), min(img.height, cy + radius + 1)):
        for xx in range(max(0, cx - radius), min(img.width, cx + radius + 1)):
            if (xx - cx) ** 2 + (yy - cy) ** 2 > radius * radius:
                continue
            p = img.pixel(xx, yy)
            if all(abs(p[i] - rgb[i]) <= tol for i in range(3)):
                return True
    return False


def count_colour(img, rgb, tol=12):
    n = 0
    px = img.rgb
    for i in range(0, len(px), 3):
        if abs(px[i] - rgb[0]) <= tol and abs(px[i + 1] - rgb[1]) <= tol and abs(px[i + 2] - rgb[2]) <= tol:
            n += 1
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    ap.add_argument("--viewer", default=os.path.join(os.path.dirname(__file__), "..", "..", "tools", "viewer.html"))
    ap.add_argument("--work", help="directory for the test's files (default: a temporary one, removed)")
    args = ap.parse_args()
    t_start = time.monotonic()
    viewer = os.path.abspath(args.viewer)
    work = os.path.abspath(args.work) if args.work else tempfile.mkdtemp(prefix="viewer-test-")
    os.makedirs(work, exist_ok=True)
    checks = Checks()
    check = checks.check

    def write(name, text):
        path = os.path.join(work, name)
        with open(path, "w", newline="") as f:
            f.write(text)
        return path

    def url(csv, **kw):
        q = {"csv": csv, "play": "0", "yaw": "30", "pitch": "20", "zoom": "1"}
        q.update({k: str(v) for k, v in kw.items()})
        return "file://" + urllib.parse.quote(viewer) + "?" + urllib.parse.urlencode(q)

    # -- the files ------------------------------------------------------------------------
    rows = motion_rows()
    good = write("motion.csv", csv_text(rows))
    # The same motion: CRLF, blanks around fields, an extra column, rows shuffled, blank lines.
    rnd = random.Random(18)
    shuffled = rows[:]
    rnd.shuffle(shuffled)
    messy_lines = [" frame , chain,point ,note, x,y , z "] + [
        " %d, %d ,%d,n%d, %s ,%s,  %s " % (r[0], r[1], r[2], i, repr(r[3]), repr(r[4]), repr(r[5]))
        for i, r in enumerate(shuffled)]
    messy = write("messy.csv", "\ufeff" + "\r\n".join(messy_lines) + "\r\n\r\n")
    side_colours = ["#00a0a0", "#a000a0", "#c08000"]
    sidecar = {
        "format": "topocoords-frames-sidecar", "version": 1, "title": "test motion",
        "frame_time": 0.5,
        "chains": [{"name": "arm \"L\"", "radius": 0.06, "rigid": False, "color": side_colours[0]},
                   {"name": "arm R", "radius": None, "rigid": False, "color": side_colours[1]},
                   {"name": "ring", "radius": None, "rigid": True, "color": side_colours[2]}],
        "writhe": [{"name": "L / R", "chains": [0, 1], "values": [0.0, 0.25, 0.5, None, 1.0]}],
    }
    with_side = write("with_sidecar.csv", csv_text(rows))
    write("with_sidecar.csv.json", json.dumps(sidecar))
    mismatch = write("mismatch.csv", csv_text(rows))
    write("mismatch.csv.json", json.dumps(dict(sidecar, chains=sidecar["chains"][:2])))
    version2 = write("version2.csv", csv_text(rows))
    write("version2.csv.json", json.dumps(dict(sidecar, version=2)))
    bad = {}
    bad["missing column"] = (write("bad_column.csv", csv_text([r[:5] for r in rows], "frame,chain,point,x,y")),
                             ["line 1", '"z"'])
    nonnum = [list(r) for r in rows]
    nonnum[3][3] = "abc"  # data row 4 = line 5
    bad["non-numeric value"] = (write("bad_number.csv", csv_text(nonnum)), ["line 5", '"abc" is not a number'])
    one = [r for r in rows if not (r[0] == 2 and r[1] == 1 and r[2] > 0)]
    one_line = 2 + one.index(next(r for r in one if r[0] == 2 and r[1] == 1))
    bad["chain with one point"] = (write("bad_one_point.csv", csv_text(one)),
                                   ["line %d" % one_line, "frame 2, chain 1 has 1 point"])
    gap = [r for r in rows if not (r[0] == 1 and r[1] == 0 and r[2] == 2)]
    bad["missing point"] = (write("bad_gap.csv", csv_text(gap)), ["frame 1, chain 0: point 2 is missing"])
    dup = rows[:7] + [rows[5]] + rows[7:]
    bad["duplicate row"] = (write("bad_dup.csv", csv_text(dup)), ["line 9", "appears twice (also on line 7)"])
    # 100k rows: 1000 frames of 4 chains of 25 points.
    big_rows = []
    for f in range(1000):
        for c in range(4):
            for p in range(25):
                a = 0.01 * f + 0.25 * p
                big_rows.append("%d,%d,%d,%.9g,%.9g,%.9g" % (f, c, p, 0.3 * c + 0.05 * p, 0.2 * (c - 1.5) + 0.1 * (a % 1), 0.04 * p))
    big = write("big.csv", "frame,chain,point,x,y,z\n" + "\n".join(big_rows) + "\n")

    timings = {}
    try:
        t = time.monotonic()
        browser = Browser(args.chromium, WIDTH, HEIGHT)
        timings["start"] = time.monotonic() - t
    except (BrowserError, OSError) as e:
        print("cannot start chromium (%s): %s" % (args.chromium, e))
        return 1
    try:
        def no_script_error(what):
            err = browser.evaluate("document.documentElement.dataset.jsError || null")
            check(err is None, "%s: no script error (%s)" % (what, err))

        def open_page(u):
            probe = json.loads(browser.navigate(u, READY))
            no_script_error(urllib.parse.unquote(u.split("?", 1)[-1]))
            return probe

        def text_of(id_):
            return browser.evaluate("(e => e && !e.hidden && e.offsetHeight > 0 ? e.textContent : null)"
                                    "(document.getElementById(%s))" % json.dumps(id_))

        # -- 1. frame 3 of the motion, default colours; frame 0 for contrast ------------------
        p3 = open_page(url(good, frame=3))
        check(p3.get("status") == "ready" and p3.get("frame") == 3, "motion.csv frame 3 loads: %s" % p3.get("status"))
        check(p3.get("frames") == FRAMES and p3.get("chains") == CHAINS and p3.get("rows") == len(rows),
              "frames, chains, rows: %s %s %s" % (p3.get("frames"), p3.get("chains"), p3.get("rows")))
        check(p3.get("colors") == DEFAULT_COLOURS, "default palette: %s" % p3.get("colors"))
        check(p3.get("names") == ["chain %d" % c for c in range(CHAINS)], "default names: %s" % p3.get("names"))
        check(p3.get("viewport") == [WIDTH, HEIGHT], "viewport %s" % p3.get("viewport"))
        info = text_of("frameinfo") or ""
        check("frame 3 of 5" in info, "frame info shows frame 3 of 5: %r" % info)
        legend = text_of("legend") or ""
        check(all("chain %d" % c in legend for c in range(CHAINS)), "legend lists chain 0..2: %r" % legend)
        img3 = browser.screenshot()
        check((img3.width, img3.height) == (WIDTH, HEIGHT), "screenshot size %dx%d" % (img3.width, img3.height))
        p0 = open_page(url(good, frame=0))
        img0 = browser.screenshot()
        pts3 = {(c, k): (x, y) for c, k, x, y in p3["points"]}
        pts0 = {(c, k): (x, y) for c, k, x, y in p0["points"]}
        check(len(pts3) == CHAINS * POINTS and len(pts0) == CHAINS * POINTS,
              "every point projected: %d, %d" % (len(pts3), len(pts0)))
        for (c, k), (x, y) in sorted(pts3.items()):
            x0, y0 = pts0[(c, k)]
            check(((x - x0) ** 2 + (y - y0) ** 2) ** 0.5 > 20, "test design: chain %d point %d moves > 20 px" % (c, k))
            rgb = hex_rgb(DEFAULT_COLOURS[c])
            check(colour_near(img3, x, y, rgb), "frame 3: chain %d colour near point %d (%.0f, %.0f)" % (c, k, x, y))
            check(not colour_near(img3, x0, y0, rgb), "frame 3: no chain %d colour at its frame-0 point %d" % (c, k))
            check(colour_near(img0, x0, y0, rgb), "frame 0: chain %d colour near point %d" % (c, k))
            check(not colour_near(img0, x, y, rgb), "frame 0: no chain %d colour at its frame-3 point %d" % (c, k))

        # -- 2. orientation: yaw 0, pitch 0 looks along -x; up=z: +y right, +z up; up=y: +y up --
        pz = open_page(url(good, frame=3, yaw=0, pitch=0))
        ptz = {(c, k): (x, y) for c, k, x, y in pz["points"]}
        check(all(ptz[(0, k + 1)][0] > ptz[(0, k)][0] for k in range(POINTS - 1)), "up=z, yaw 0: +y is to the right")
        check(ptz[(2, 0)][1] < ptz[(0, 0)][1], "up=z: higher z is higher on the screen")
        py = open_page(url(good, frame=3, yaw=0, pitch=0, up="y"))
        pty = {(c, k): (x, y) for c, k, x, y in py["points"]}
        check(all(pty[(0, k + 1)][1] < pty[(0, k)][1] for k in range(POINTS - 1)), "up=y: +y is up on the screen")

        # -- 3. CRLF, BOM, blanks, an extra column, shuffled rows: the same drawing -------------
        pm = open_page(url(messy, frame=3))
        ptm = {(c, k): (x, y) for c, k, x, y in pm.get("points", [])}
        check(pm.get("status") == "ready", "messy.csv loads: %s %s" % (pm.get("status"), text_of("error")))
        check(ptm.keys() == pts3.keys() and all(abs(ptm[q][0] - pts3[q][0]) < 0.02 and abs(ptm[q][1] - pts3[q][1]) < 0.02
                                               for q in pts3), "messy.csv projects like motion.csv")

        # -- 4. the sidecar: names, colours, radius, rigid, the writhe plot ---------------------
        ps = open_page(url(with_side, frame=3))
        check(ps.get("sidecar") is True and ps.get("names") == ['arm "L"', "arm R", "ring"], "sidecar names: %s" % ps.get("names"))
        check(ps.get("colors") == side_colours, "sidecar colours: %s" % ps.get("colors"))
        check(text_of("warning") is None, "no warning for a valid sidecar: %r" % text_of("warning"))
        legend = text_of("legend") or ""
        check('arm "L"' in legend and "rigid" in legend, "legend shows names and rigid: %r" % legend)
        check(text_of("plotbox") is not None, "the writhe plot is shown")
        info = text_of("frameinfo") or ""
        check("t = 1.500 s" in info, "frame_time 0.5: frame 3 at t = 1.5 s: %r" % info)
        imgs = browser.screenshot()
        for c, k, x, y in ps["points"]:
            check(colour_near(imgs, x, y, hex_rgb(side_colours[c])), "sidecar colour of chain %d near point %d" % (c, k))
        n_radius = count_colour(imgs, hex_rgb(side_colours[0]))
        pn = open_page(url(with_side, frame=3, radii=0))
        n_plain = count_colour(browser.screenshot(), hex_rgb(side_colours[0]))
        check(n_radius > 2 * n_plain > 0, "radius 0.06 draws chain 0 thicker: %d vs %d pixels" % (n_radius, n_plain))
        check(pn.get("status") == "ready", "radii=0 loads")

        # -- 5. invalid sidecars: a message, the CSV still shown --------------------------------
        pw = open_page(url(mismatch, frame=3))
        warning = text_of("warning") or ""
        check(pw.get("status") == "ready" and "lists 2 chains, the CSV has 3" in warning,
              "chain count mismatch warns: %r" % warning)
        check(pw.get("colors") == DEFAULT_COLOURS and len(pw.get("points", [])) == CHAINS * POINTS,
              "mismatch: the CSV drawn with default colours")
        imgw = browser.screenshot()
        check(all(colour_near(imgw, x, y, hex_rgb(DEFAULT_COLOURS[c])) for c, k, x, y in pw["points"]),
              "mismatch: chains drawn")
        pv = open_page(url(version2, frame=3))
        warning = text_of("warning") or ""
        check(pv.get("status") == "ready" and "version" in warning, "version 2 sidecar warns: %r" % warning)

        # -- 6. malformed CSVs: a visible message with the line ---------------------------------
        for what, (path, needles) in bad.items():
            pb = open_page(url(path, frame=3))
            message = text_of("error") or ""
            check(pb.get("status") == "error", "%s: status error (got %s)" % (what, pb.get("status")))
            check(all(n in message for n in needles), "%s: message %r contains %s" % (what, message, needles))
            if what in ("missing column", "non-numeric value", "chain with one point"):
                n_err = count_colour(browser.screenshot(), ERROR_RGB, tol=8)
                check(n_err > 3000, "%s: the message box is on screen (%d pixels)" % (what, n_err))
        pe = open_page(url(os.path.join(work, "no_such_file.csv")))
        check(pe.get("status") == "error" and "Cannot load" in (text_of("error") or ""), "missing file: message")
        pempty = json.loads(browser.navigate("file://" + urllib.parse.quote(viewer), READY))
        check(pempty.get("status") == "empty" and text_of("hint") is not None, "no csv=: the hint is shown")

        # -- 6b. the mouse and the keys: orbit, zoom, step, play / pause ---------------------
        pi = open_page(url(good, frame=1))
        probe = lambda: json.loads(browser.evaluate("document.getElementById('probe').textContent"))
        mouse = lambda kind, x, y, **kw: browser.call("Input.dispatchMouseEvent", dict(
            {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}, **kw))
        mouse("mousePressed", 280, 200, buttons=1)
        mouse("mouseMoved", 330, 220, buttons=1)
        mouse("mouseReleased", 330, 220, buttons=0)
        pd = probe()
        check(abs(pd["view"]["yaw"] - (30 - 0.4 * 50)) < 1e-9 and abs(pd["view"]["pitch"] - (20 + 0.4 * 20)) < 1e-9,
              "drag orbits: yaw %s pitch %s" % (pd["view"]["yaw"], pd["view"]["pitch"]))
        browser.call("Input.dispatchMouseEvent", {"type": "mouseWheel", "x": 280, "y": 200, "deltaX": 0, "deltaY": -200})
        pw2 = probe()
        check(pw2["view"]["zoom"] > 1.2, "the wheel zooms in: %s" % pw2["view"]["zoom"])
        key = lambda k, code: [browser.call("Input.dispatchKeyEvent", {"type": t, "key": k, "code": code})
                               for t in ("keyDown", "keyUp")]
        key("ArrowRight", "ArrowRight")
        check(probe()["frame"] == 2, "right arrow steps to frame 2")
        key("r", "KeyR")
        pr = probe()
        check(pr["view"] == dict(pi["view"], yaw=30, pitch=20, zoom=1), "r resets the view: %s" % pr["view"])
        # Space plays: the page's current frame (state.frame; the probe is not written while
        # playing) takes at least two values within 5 s (1/30 s a frame; late animation frames
        # on a loaded machine only delay it). Space again pauses: the probe then shows the
        # current frame, and it stays. (The motion loops: a single read after a fixed sleep can
        # land on the start frame again, which made the old check fail under CI's load.)
        key(" ", "Space")
        seen = {browser.evaluate("state.frame")}
        deadline = time.monotonic() + 5.0
        while len(seen) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
            seen.add(browser.evaluate("state.frame"))
        check(len(seen) >= 2, "space plays: frames seen %s" % sorted(seen))
        key(" ", "Space")
        paused = probe()["frame"]
        check(paused == browser.evaluate("state.frame"), "space pauses: the probe shows frame %s" % paused)
        time.sleep(0.3)
        check(probe()["frame"] == paused and browser.evaluate("state.playing") is False,
              "space pauses: frame %s, then %s" % (paused, probe()["frame"]))
        no_script_error("mouse and keys")

        # -- 7. 100k rows -----------------------------------------------------------------------
        t = time.monotonic()
        pbig = open_page(url(big, frame=500))
        timings["big_wall"] = time.monotonic() - t
        check(pbig.get("status") == "ready" and pbig.get("rows") == 100000 and pbig.get("frames") == 1000,
              "100k rows load: %s %s" % (pbig.get("status"), pbig.get("rows")))
        timings["big_parse_ms"] = pbig.get("parse_ms")
        timings["big_load_ms"] = pbig.get("load_ms")
        check((pbig.get("load_ms") or 1e9) < 2000, "100k rows: read + parse + first frame in %s ms (< 2000)" % pbig.get("load_ms"))

        # -- 8. the file picker: the CSV and its sidecar chosen together ------------------------
        browser.navigate("file://" + urllib.parse.quote(viewer) + "?frame=3", READY)
        browser.evaluate("document.documentElement.dataset.status = 'picking'")
        browser.set_files("#file", [with_side, with_side + ".json"])
        pp = json.loads(browser.navigate_wait(READY))
        check(pp.get("status") == "ready" and pp.get("names") == ps.get("names") and pp.get("frame") == 3,
              "file picker: CSV + sidecar shown at frame 3: %s %s" % (pp.get("status"), pp.get("names")))
        check(pp.get("points") == ps.get("points"), "file picker: the same drawing as ?csv=")
        browser.evaluate("document.documentElement.dataset.status = 'picking'")
        browser.set_files("#file", [big])
        pq = json.loads(browser.navigate_wait(READY))
        timings["big_picker_ms"] = pq.get("load_ms")
        check(pq.get("status") == "ready" and pq.get("rows") == 100000 and (pq.get("load_ms") or 1e9) < 2000,
              "file picker: 100k rows in %s ms (< 2000)" % pq.get("load_ms"))
        no_script_error("file picker")
    except Exception as e:  # a missing probe field, a browser timeout: the test stops there
        traceback.print_exc()
        check(False, "test stopped: %s: %s" % (type(e).__name__, e))
    finally:
        browser.close()
        if not args.work:
            shutil.rmtree(work, ignore_errors=True)
    timings["total"] = time.monotonic() - t_start
    print("viewer test: %d checks passed, %d failed; chromium start %.1f s; 100k rows: parse %s ms, "
          "load %s ms (page), %.2f s (navigation), %s ms (file picker); total %.1f s"
          % (checks.passed, len(checks.failures), timings.get("start", 0), _ms(timings.get("big_parse_ms")),
             _ms(timings.get("big_load_ms")), timings.get("big_wall", 0), _ms(timings.get("big_picker_ms")),
             timings["total"]))
    return 1 if checks.failures else 0


def _ms(v):
    return "?" if v is None else "%.0f" % v


if __name__ == "__main__":
    sys.exit(main())
