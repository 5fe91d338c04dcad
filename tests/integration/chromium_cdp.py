"""A real browser for the tests: Debian's headless Chromium driven over the DevTools protocol
on a pipe (--remote-debugging-pipe: no port, no extra package), with helpers to evaluate
JavaScript in a page, take screenshots and tell whether a part of one is blank."""
import base64
import io
import json
import os
import shutil
import subprocess
import tempfile
import time

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


class CDPError(RuntimeError):
    pass


class Browser:
    """One headless Chromium with a fresh profile; one page (tab) at a time."""

    def __init__(self, width=1280, height=1800):
        if not os.path.exists(CHROMIUM):
            raise unittest_skip("Debian's chromium is not installed (scripts/install-deps)")
        self.profile = tempfile.mkdtemp(prefix="tcrig-chromium-")
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()

        def fds():
            # the pipes may themselves be fds 3 and 4: move them out of the way first; dup2
            # makes the copies inheritable (os.pipe's are close-on-exec)
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", "--no-first-run", "--no-default-browser-check",
             "--disable-extensions", "--hide-scrollbars", "--remote-debugging-pipe",
             "--user-data-dir=" + self.profile, "--window-size=%d,%d" % (width, height),
             "about:blank"],
            preexec_fn=fds, close_fds=False, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        self.session = None
        self.width, self.height = width, height

    # -- the protocol --------------------------------------------------------------------------
    def _send(self, method, params=None, session=True):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        return self._id

    def _recv(self):
        while b"\0" not in self._buf:
            chunk = os.read(self._from_chrome, 1 << 20)
            if not chunk:
                raise CDPError("chromium closed the pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, params=None, session=True, timeout=60):
        want = self._send(method, params, session)
        end = time.time() + timeout
        while time.time() < end:
            m = self._recv()
            if m.get("id") == want:
                if "error" in m:
                    raise CDPError("%s: %s" % (method, m["error"]))
                return m.get("result", {})
        raise CDPError("%s: no answer in %d s" % (method, timeout))

    # -- pages -----------------------------------------------------------------------------------
    def open(self, url, mobile=False, width=None, height=None):
        """Opens url in a new page (closing the last); mobile emulates a phone's screen."""
        if self.session:
            self.call("Target.closeTarget", {"targetId": self.target}, session=False)
            self.session = None
        self.target = self.call("Target.createTarget", {"url": "about:blank"},
                                session=False)["targetId"]
        self.session = self.call("Target.attachToTarget",
                                 {"targetId": self.target, "flatten": True},
                                 session=False)["sessionId"]
        self.call("Page.enable")
        self.call("Runtime.enable")
        w, h = width or self.width, height or self.height
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": w, "height": h, "deviceScaleFactor": 2 if mobile else 1,
                   "mobile": bool(mobile)})
        self.call("Page.navigate", {"url": url})

    def eval(self, expr):
        """Value of a JavaScript expression in the page (awaits promises)."""
        r = self.call("Runtime.evaluate", {"expression": expr, "returnByValue": True,
                                           "awaitPromise": True})
        if "exceptionDetails" in r:
            raise CDPError("%s: %s" % (expr, r["exceptionDetails"].get("text")))
        return r["result"].get("value")

    def wait_for(self, expr, timeout=60, poll=0.25):
        end = time.time() + timeout
        last = None
        while time.time() < end:
            try:
                last = self.eval(expr)
                if last:
                    return last
            except CDPError:
                pass
            time.sleep(poll)
        raise AssertionError("page: %s stayed false for %d s (last %r)" % (expr, timeout, last))

    def screenshot(self, path, full_page=True):
        params = {"format": "png"}
        if full_page:
            m = self.call("Page.getLayoutMetrics")
            size = m.get("cssContentSize") or m["contentSize"]
            params["clip"] = {"x": 0, "y": 0, "width": size["width"], "height": size["height"],
                              "scale": 1}
            params["captureBeyondViewport"] = True
        data = base64.b64decode(self.call("Page.captureScreenshot", params)["data"])
        with open(path, "wb") as f:
            f.write(data)
        return data

    def rect(self, selector):
        """Bounding box {x, y, width, height} of the first element matching selector (page
        coordinates, so that it matches a full-page screenshot)."""
        return self.eval("(function(){var e=document.querySelector(%s);if(!e)return null;"
                         "var r=e.getBoundingClientRect();return {x:r.left+window.scrollX,"
                         "y:r.top+window.scrollY,width:r.width,height:r.height};})()"
                         % json.dumps(selector))

    def close(self):
        try:
            self.call("Browser.close", session=False, timeout=5)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._to_chrome, self._from_chrome):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)


def unittest_skip(msg):
    import unittest
    return unittest.SkipTest(msg)


def ink(png, box, scale=1.0):
    """Fraction of the pixels in box (page coordinates) that are not near-white, and how many
    distinct strong colours they have: a plot that drew data has lines of its colours."""
    from PIL import Image
    img = Image.open(io.BytesIO(png)).convert("RGB")
    x0, y0 = int(box["x"] * scale), int(box["y"] * scale)
    x1, y1 = int((box["x"] + box["width"]) * scale), int((box["y"] + box["height"]) * scale)
    crop = img.crop((x0, y0, x1, y1))
    px = list(crop.getdata())
    if not px:
        return 0.0, 0
    dark = [p for p in px if min(p) < 200]
    colours = set()
    for r, g, b in dark:
        if max(r, g, b) - min(r, g, b) > 60:  # saturated: a data line, not grey axes or text
            colours.add((r // 32, g // 32, b // 32))
    return len(dark) / len(px), len(colours)
