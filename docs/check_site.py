"""The documentation site as a reader sees it (make docs-check): every page in headless Chromium, and the demo
recording's first view in the Rerun viewer.

1. Serves the built site (``site/``) on a free localhost port and loads every page in Debian's Chromium, driven by
   Selenium through Debian's chromedriver (no browser or driver download: the flags below suit a closed network).
   A page fails when its HTTP status is not 200, when an image on it does not load (HTTP status of its URL, or a
   natural width or height of 0 once the page has loaded) or when the browser's console has an error (which also
   catches a failed request for a script, a style sheet or a font). Screenshots of the home page, one tutorial and
   the references go to ``--screenshots``.
2. Opens ``--recording`` in the real Rerun viewer (``rerun FILE --renderer vulkan --window-size 1600x1000
   --screenshot-to FILE`` under Xvfb, Mesa's Vulkan driver llvmpipe) and saves its first view; then the same
   recording with a blueprint whose active tab is the first run index with every controller.

    python docs/check_site.py --site site --recording runs/demo/recording.rrd --screenshots docs/screenshots

Exit code 0 when every page and image loaded without a console error and both viewer screenshots were written.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMEDRIVER = ("/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage")
#: pages screenshotted (site paths) and their file names
SCREENSHOTS = {"": "home.png", "getting-started/": "getting-started.png",
               "tutorials/your-controller/": "tutorial-your-controller.png",
               "reference/scenario/": "reference-scenario.png", "reference/api/": "reference-api.png"}
WINDOW = (1280, 1000)


def _serve(site: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

    class Server(http.server.ThreadingHTTPServer):
        def handle_error(self, request: object, client_address: object) -> None:
            if not isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):  # a browser that hung up
                super().handle_error(request, client_address)

    server = Server(("127.0.0.1", 0), functools.partial(Quiet, directory=str(site)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


def _pages(site: Path) -> list[str]:
    """Site paths of every page (directory URLs), home first."""
    pages = sorted(p.parent.relative_to(site).as_posix() + "/" for p in site.rglob("index.html"))
    pages = ["" if p == "./" else p for p in pages]
    return sorted(pages, key=lambda p: (p != "", p))


def _first(paths: tuple[str, ...], what: str) -> str:
    for path in paths:
        if Path(path).exists():
            return path
    found = shutil.which(Path(paths[0]).name)
    if found:
        return found
    raise SystemExit(f"check_site: {what} not found ({', '.join(paths)}); make docs-check installs it with apt-get")


def check_pages(site: Path, screenshots: Path) -> list[str]:
    """Load every page; returns the problems found (empty: all good)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    server, base = _serve(site)
    problems: list[str] = []
    profile = tempfile.mkdtemp(prefix="tracksim-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = _first(CHROMIUM, "chromium")
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(_first(CHROMEDRIVER, "chromedriver")), options=options)
    try:
        driver.set_page_load_timeout(120)
        for page in _pages(site):
            url = base + page
            status = _status(url)
            if status != 200:
                problems.append(f"{url}: HTTP {status}")
                continue
            start = time.perf_counter()
            driver.get(url)
            images = driver.execute_script(
                "return Array.from(document.images).map(i => [i.currentSrc || i.src, i.complete, i.naturalWidth,"
                " i.naturalHeight]);")
            for src, complete, width, height in images:
                image_status = _status(src) if src.startswith(base) else None
                if image_status not in (None, 200) or not complete or width == 0 or height == 0:
                    problems.append(f"{url}: image {src} did not load (HTTP {image_status}, {width}×{height})")
            errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
            problems += [f"{url}: console: {e.get('message')}" for e in errors]
            print(f"  {page or '/'}: {len(images)} image(s), {len(errors)} console error(s), "
                  f"{time.perf_counter() - start:.1f} s")
            if page in SCREENSHOTS:
                driver.save_screenshot(str(screenshots / SCREENSHOTS[page]))
        missing = sorted(set(SCREENSHOTS) - set(_pages(site)))
        problems += [f"{base}{p}: page missing (no screenshot)" for p in missing]
    finally:
        driver.quit()
        server.shutdown()
        shutil.rmtree(profile, ignore_errors=True)
    return problems


def _other_tab_blueprint(recording: Path, out: Path) -> bool:
    """A blueprint of the demo's runs with the first run index's every-controller tab active (from the run
    directory next to the recording); False if that directory lacks what it needs."""
    import numpy as np

    from tracksim.execution.runner import scenario_world
    from tracksim.output.files import read_run_csv
    from tracksim.output.recording import CourseView, runs_blueprint
    from tracksim.scenario import load_scenario

    run_dir = recording.parent
    try:
        meta = json.loads((run_dir / "meta.json").read_text())
        scenario = load_scenario(run_dir / "scenario.toml")
    except (OSError, ValueError):
        return False
    runs = [(r["controller"], int(r["run_index"])) for r in meta.get("results", [])]
    controllers = list(dict.fromkeys(c for c, _ in runs))
    if len(controllers) < 2:
        return False
    world = scenario_world(scenario, int(meta["seed"]))
    xy = np.asarray(world.course.points_xy)
    z = world.terrain.height_at(xy[:, 0], xy[:, 1]) if world.terrain is not None else np.zeros(len(xy))
    end = 0.0
    for csv in (run_dir / "runs").glob("*_run*.csv"):
        t = read_run_csv(csv).get("time_s")
        if t is not None and len(t):
            end = max(end, float(t[-1]))
    blueprint = runs_blueprint(runs, view=CourseView.of(np.column_stack([xy, z])), end_time_s=end or None,
                               active_tab=len(runs))
    blueprint.save("tracksim", str(out))
    return True


def viewer_screenshot(files: list[Path], out: Path, timeout_s: float = 600.0) -> str | None:
    """The Rerun viewer's first view of ``files`` (a recording, optionally a blueprint) as ``out``; the problem
    or None."""
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    xvfb = shutil.which("xvfb-run")
    if rerun is None or xvfb is None:
        return f"rerun viewer: {'rerun' if rerun is None else 'xvfb-run'} not found"
    command = [xvfb, "-a", "-s", "-screen 0 1600x1000x24", rerun, *map(str, files), "--renderer", "vulkan",
               "--window-size", "1600x1000", "--screenshot-to", str(out)]
    env = dict(os.environ, CI="true", RUST_LOG="warn")  # CI=true: no analytics prompt
    try:
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return f"rerun viewer: no screenshot within {timeout_s:.0f} s"
    if done.returncode != 0 or not out.is_file():
        tail = " ".join((done.stderr or done.stdout).split()[-30:])
        return f"rerun viewer: exit {done.returncode}, no {out.name}: {tail}"
    _halve_if_hidpi(out, 1600)
    print(f"  rerun: {out}")
    return None


def _halve_if_hidpi(png: Path, width_px: int) -> None:
    """The viewer renders at twice the window size (a 2× pixel ratio): store the window's size (a quarter of the
    bytes)."""
    from PIL import Image

    with Image.open(png) as image:
        if image.width <= width_px:
            return
        small = image.convert("RGB").resize((width_px, round(image.height * width_px / image.width)),
                                            Image.Resampling.LANCZOS)
    small.save(png, optimize=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--site", type=Path, default=REPO / "site")
    parser.add_argument("--recording", type=Path, help="a recording to screenshot in the Rerun viewer")
    parser.add_argument("--screenshots", type=Path, default=REPO / "docs" / "screenshots")
    parser.add_argument("--skip-pages", action="store_true", help="only the viewer screenshots")
    args = parser.parse_args()
    if not (args.site / "index.html").is_file():
        print(f"check_site: {args.site}/index.html missing: build the site first (make docs)", file=sys.stderr)
        return 2
    args.screenshots.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    if not args.skip_pages:
        print(f"check_site: pages of {args.site} in headless Chromium")
        problems += check_pages(args.site, args.screenshots)
    if args.recording is not None:
        print(f"check_site: {args.recording} in the Rerun viewer")
        problem = viewer_screenshot([args.recording], args.screenshots / "rerun-demo.png")
        problems += [problem] if problem else []
        with tempfile.TemporaryDirectory() as tmp:
            blueprint = Path(tmp) / "all-controllers.rbl"
            if _other_tab_blueprint(args.recording, blueprint):
                problem = viewer_screenshot([args.recording, blueprint],
                                            args.screenshots / "rerun-demo-all-controllers.png")
                problems += [problem] if problem else []
            else:
                problems.append(f"{args.recording}: no run directory beside it for the every-controller tab")
    for problem in problems:
        print(f"FAIL {problem}", file=sys.stderr)
    print(f"check_site: {'ok' if not problems else f'{len(problems)} problem(s)'}")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
