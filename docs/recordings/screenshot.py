"""A screenshot of a recording in rerun's web viewer, rendered by headless Chromium.

    python docs/recordings/screenshot.py <file.rrd> <out.png> [--wait 25]

Needs Debian's chromium and chromium-driver (`apt-get install chromium chromium-driver`) and
selenium in the Python that runs this (`pip install selenium`; not a project dependency). It
serves the file with the venv's `rerun --serve-web` (web viewer on :9090, gRPC on :9876), opens the
viewer with a software WebGL rasterizer, waits for it to load and saves the window as PNG. The
viewer's own telemetry and example-list requests fail offline; that does not affect the view.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

RERUN = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "rerun"
URL = "http://localhost:9090/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9876%2Fproxy"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--wait", type=float, default=25.0, help="seconds for the viewer to load and draw")
    args = parser.parse_args()
    server = subprocess.Popen(
        [str(RERUN), "--serve-web", "--web-viewer-port", "9090", args.rrd],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # .venv/bin/rerun starts the viewer binary as a child: stop the group
    )
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"):
        options.add_argument(flag)
    options.add_argument("--window-size=1800,1100")
    try:
        time.sleep(3)  # the server loads the file
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
        try:
            driver.get(URL)
            time.sleep(args.wait)
            driver.save_screenshot(args.png)
        finally:
            driver.quit()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    print(f"wrote {args.png}", file=sys.stderr)


if __name__ == "__main__":
    main()
