"""Load the built site's index and CLI reference in a real headless browser (Debian's chromium), check that their
headings are there once the page has rendered, and save a screenshot of each (site/_check/*.png) to look at.
``make docs-check`` runs it after ``make docs``; exit 1 names what is missing."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "site"
CHECKS = SITE / "_check"
TOOLS = ("spawn_platoon", "simulate", "sweep", "analyze", "theory", "bag_info", "replay_bag", "topic", "service")
#: Each page, and the headings a reader must find on it.
PAGES = {
    "index.html": ["platoon", "Quick start"],
    "reference/cli.html": ["Command-line tools", *(f"{tool}.py" for tool in TOOLS)],
}


#: Flags each page must show: one of each tool whose parser the CLI reference reads (argparse's output, rendered), and
#: one in a tool's prose, where smartquotes would make its two hyphens a dash (docs/conf.py).
FLAGS = {
    "reference/cli.html": [
        *("--hp", "--preset", "--scaling", "--delay-steps", "--read-ahead-queue-size", "--spin-time", "--partial"),
        "a bag in --out/--name",
    ]
}


class Headings(HTMLParser):
    """The text of every h1 and h2 of a document."""

    def __init__(self) -> None:
        super().__init__()
        self.found: list[str] = []
        self._inside = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag in ("h1", "h2"):
            self._inside, self.found = True, [*self.found, ""]

    def handle_endtag(self, tag: str) -> None:
        if tag in ("h1", "h2"):
            self._inside = False

    def handle_data(self, data: str) -> None:
        if self._inside:
            self.found[-1] += data


def chromium(*flags: str, url: str) -> str:
    with tempfile.TemporaryDirectory() as profile:  # a profile of its own: no state carried between runs
        command = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={profile}", *flags, url]
        return subprocess.run(command, capture_output=True, text=True, timeout=120, check=True).stdout


def main() -> int:
    CHECKS.mkdir(parents=True, exist_ok=True)
    missing: list[str] = []
    for page, wanted in PAGES.items():
        url = (SITE / page).as_uri()
        parser = Headings()
        dom = chromium("--dump-dom", url=url)
        parser.feed(dom)
        headings = [text.replace("¶", "").strip() for text in parser.found]
        missing += [f"{page}: no heading {heading!r} (found {headings})" for heading in wanted if heading not in headings]
        missing += [f"{page}: no {flag!r} in the rendered page" for flag in FLAGS.get(page, ()) if flag not in dom]
        screenshot = CHECKS / (page.replace("/", "-").removesuffix(".html") + ".png")
        chromium(f"--screenshot={screenshot}", "--window-size=1280,1600", "--hide-scrollbars", url=url)
        print(f"{page}: {len(headings)} headings, screenshot {screenshot.relative_to(ROOT)}")
    for line in missing:
        print(line, file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
