"""The clip page screenshot of the README (docs/web_clip_page.png), from the demo class.

    python bench/screenshot_web.py

Starts `tennis-coach serve --demo` on a temporary data folder, waits for the demo clips, and
takes the page of the first student's last clip with Playwright in Debian's chromium.
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from _shared import ROOT

sys.path.insert(0, str(ROOT / "tests"))
from web_support import Server  # noqa: E402

OUT = ROOT / "docs" / "web_clip_page.png"


def main() -> None:
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        server = Server(Path(tmp) / "data", "--demo")
        try:
            clip_url = _demo_clip(server)
            with sync_playwright() as play:
                browser = play.chromium.launch(executable_path=shutil.which("chromium"),
                                               args=["--no-sandbox"])
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(server.url + clip_url)
                page.wait_for_function("document.getElementById('video').readyState >= 2")
                page.evaluate("v => { v.currentTime = 1.2; }", page.query_selector("#video"))
                page.wait_for_timeout(500)
                page.screenshot(path=str(OUT), full_page=False)
                browser.close()
        finally:
            server.kill()
    print(f"wrote {OUT}")


def _demo_clip(server: Server) -> str:
    """The URL of the demo's first student's last clip, once every demo clip is done."""
    page = server.client.get("/classes/1/students/1").text
    ids = [int(i) for i in re.findall(r'data-status="/api/classes/1/clips/(\d+)"', page)]
    deadline = time.monotonic() + 900
    while time.monotonic() < deadline:
        states = [server.client.get(f"/api/classes/1/students/{s}/clips").json()
                  for s in (1, 2, 3)]
        if all(c["status"] in ("done", "failed") for clips in states for c in clips):
            return f"/classes/1/clips/{max(ids)}"
        time.sleep(1)
    raise TimeoutError("the demo clips did not finish")


if __name__ == "__main__":
    main()
