"""Screenshots of the dashboards and the report with headless Chromium (Debian's `chromium` package).

    python reports/screenshots/capture.py URL OUT.png [--width 1400 --height 900]
        [--click "CSS selector"]... [--wait 8] [--scroll-to "CSS selector"]

Drives Chromium over its DevTools protocol (the `websockets` package Prefect
already depends on): opens URL, waits, clicks each ``--click`` selector in turn
(e.g. the MLflow runs table's expand buttons, to show the nested runs), and
writes a PNG of the viewport.
"""

from __future__ import annotations

import argparse
import base64
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path


def _devtools_page(port: int, timeout_s: float = 30.0) -> str:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2) as r:
                pages = [t for t in json.loads(r.read()) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        time.sleep(0.3)
    raise RuntimeError("Chromium's DevTools endpoint did not answer")


def capture(url: str, out: Path, width: int, height: int, clicks: list[str], wait_s: float, port: int = 9333,
            scroll_to: str | None = None) -> Path:
    from websockets.sync.client import connect

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        raise SystemExit("no chromium on PATH: apt-get install -y chromium")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen([chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                                 f"--remote-debugging-port={port}", f"--user-data-dir={profile}",
                                 f"--window-size={width},{height}", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            with connect(_devtools_page(port), max_size=64 * 2**20) as ws:
                counter = iter(range(1, 10**6))

                def call(method: str, **params):
                    msg_id = next(counter)
                    ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
                    while True:
                        reply = json.loads(ws.recv())
                        if reply.get("id") == msg_id:
                            if "error" in reply:
                                raise RuntimeError(f"{method}: {reply['error']}")
                            return reply.get("result", {})

                call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
                call("Page.navigate", url=url)
                time.sleep(wait_s)
                for selector in clicks:
                    js = (f"(() => {{ const els = [...document.querySelectorAll({json.dumps(selector)})]; "
                          "els.forEach(e => e.click()); return els.length; })()")
                    reply = call("Runtime.evaluate", expression=js, returnByValue=True)
                    found = reply["result"].get("value", reply)
                    print(f"clicked {found} x {selector}")
                    time.sleep(2.0)
                if scroll_to:
                    call("Runtime.evaluate", expression=f"document.querySelector({json.dumps(scroll_to)})"
                                                        ".scrollIntoView()")
                    time.sleep(1.0)
                shot = call("Page.captureScreenshot", format="png")
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(base64.b64decode(shot["data"]))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url")
    p.add_argument("out", type=Path)
    p.add_argument("--width", type=int, default=1400)
    p.add_argument("--height", type=int, default=900)
    p.add_argument("--click", action="append", default=[])
    p.add_argument("--wait", type=float, default=8.0)
    p.add_argument("--scroll-to", default=None, help="CSS selector to scroll into view before the shot")
    args = p.parse_args()
    print(capture(args.url, args.out, args.width, args.height, args.click, args.wait, scroll_to=args.scroll_to))


if __name__ == "__main__":
    main()
