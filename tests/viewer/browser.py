"""Headless Chromium driven over the DevTools protocol on a pipe, and a PNG reader.

Python standard library only (CI has Debian packages, no PyPI). Chromium is started with
--remote-debugging-pipe: it reads JSON commands, each ended by a NUL byte, from fd 3 and writes
replies and events the same way to fd 4, so no websocket is needed. Used by test_viewer.py;
docs/viewer.md ("The browser test") says how.
"""

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
import struct
import zlib

FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--allow-file-access-from-files", "--hide-scrollbars", "--force-device-scale-factor=1",
    "--disable-extensions", "--mute-audio",
]


class BrowserError(RuntimeError):
    pass


def _high_fd(fd):
    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


class Browser:
    """One headless Chromium with one page; navigate(), evaluate(), screenshot()."""

    def __init__(self, executable, width, height, timeout=30.0):
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="viewer-test-profile-")
        # The pipes must be fds 3 (commands in) and 4 (replies out) in the browser: bash (dash has
        # no fds above 9) moves them there from wherever os.pipe put them.
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # Above fd 10 first, so that the shell's redirections cannot clobber each other.
        to_browser_r, from_browser_w = (_high_fd(to_browser_r), _high_fd(from_browser_w))
        script = 'exec "$0" "$@" 3<&%d 4>&%d %d<&- %d>&-' % (
            to_browser_r, from_browser_w, to_browser_r, from_browser_w)
        args = FLAGS + ["--remote-debugging-pipe", "--user-data-dir=" + self.profile,
                        "--window-size=%d,%d" % (width, height), "about:blank"]
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(["bash", "-c", script, executable] + args,
                                     pass_fds=(to_browser_r, from_browser_w),
                                     stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buf = b""
        self._next_id = 0
        self.session = None
        try:
            self._attach(width, height, timeout)
        except BaseException:
            self.close()  # no stray browser or profile when the start fails
            raise

    def _attach(self, width, height, timeout):
        page = None
        deadline = time.monotonic() + timeout
        while page is None:
            targets = self.call("Target.getTargets")["targetInfos"]
            page = next((t for t in targets if t["type"] == "page"), None)
            if page is None:
                if time.monotonic() > deadline:
                    raise BrowserError("no page target")
                time.sleep(0.05)
        self.session = self.call("Target.attachToTarget",
                                 {"targetId": page["targetId"], "flatten": True})["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
        self.width, self.height = width, height

    # -- protocol ---------------------------------------------------------------------------
    def _read_message(self, deadline):
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError("timeout waiting for the browser")
            ready, _, _ = select.select([self._from_browser], [], [], left)
            if ready:
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise BrowserError("the browser closed the pipe (exit %s)" % self.proc.poll())
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, params=None, session=True):
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        data = json.dumps(msg).encode() + b"\0"
        while data:
            data = data[os.write(self._to_browser, data):]
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise BrowserError("%s: %s" % (method, reply["error"]))
                return reply.get("result", {})

    # -- page -------------------------------------------------------------------------------
    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        if "exceptionDetails" in r:
            raise BrowserError("evaluate %r: %s" % (expression, r["exceptionDetails"]))
        return r["result"].get("value")

    def navigate(self, url, ready_expression, timeout=None):
        """Loads url and polls ready_expression until it is truthy; returns its value."""
        self.call("Page.navigate", {"url": url})
        return self.navigate_wait(ready_expression, timeout, url)

    def navigate_wait(self, ready_expression, timeout=None, what="the page"):
        """Polls ready_expression until it is truthy; returns its value."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            try:
                value = self.evaluate(ready_expression)
            except BrowserError:
                value = None  # the old document went away mid-evaluation
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError("not ready: %s" % what)
            time.sleep(0.02)

    def set_files(self, selector, paths):
        """Chooses files in the <input type=file> matching selector, as the user would."""
        root = self.call("DOM.getDocument", {"depth": 0})["root"]["nodeId"]
        node = self.call("DOM.querySelector", {"nodeId": root, "selector": selector})["nodeId"]
        self.call("DOM.setFileInputFiles", {"nodeId": node, "files": list(paths)})

    def screenshot(self):
        """The viewport as a decoded image (see read_png)."""
        r = self.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False})
        return read_png(base64.b64decode(r["data"]))

    def close(self):
        try:
            if self.proc.poll() is None:
                self.call("Browser.close", session=False)
        except (BrowserError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._to_browser, self._from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Image:
    """8-bit RGB pixels: pixel(x, y) -> (r, g, b)."""

    def __init__(self, width, height, rgb):
        self.width, self.height, self.rgb = width, height, rgb

    def pixel(self, x, y):
        i = 3 * (y * self.width + x)
        return self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]


def read_png(data):
    """Decodes a non-interlaced 8-bit RGB or RGBA PNG (what Chromium writes) into an Image
    (alpha dropped)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, header = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    width, height, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (2, 6) or interlace != 0:
        raise ValueError("unsupported PNG: depth %d colour type %d interlace %d" % (depth, colour, interlace))
    bpp = 3 if colour == 2 else 4
    raw = zlib.decompress(b"".join(idat))
    stride = width * bpp
    prev = bytearray(stride)
    out = bytearray(width * height * 3)
    for y in range(height):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if ftype == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 255
        elif ftype == 2:
            line = bytearray((a + b) & 255 for a, b in zip(line, prev))
        elif ftype == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif ftype == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        elif ftype != 0:
            raise ValueError("bad PNG filter %d" % ftype)
        if bpp == 3:
            out[y * stride:(y + 1) * stride] = line
        else:
            row = out[y * width * 3:(y + 1) * width * 3]
            row[0::3], row[1::3], row[2::3] = line[0::4], line[1::4], line[2::4]
            out[y * width * 3:(y + 1) * width * 3] = row
        prev = line
    return Image(width, height, bytes(out))
