"""Look at the built HTML book in a real headless browser with the network blocked.

    python book/check_html.py                       # every page of book/_build/html
    python book/check_html.py --html DIR --shot 03_linear_gaussian --png /tmp/03.png

Opens each page from ``file://`` in Chromium (Debian's ``chromium``: ``apt-get install -y
chromium``; driven by the ``playwright`` package, whose own browser download does not work
offline) with every request that is not a local file aborted, waits for MathJax to finish, and
prints per page: the maths elements in the HTML (``span.math`` / ``div.math``), the typeset
MathJax elements (``mjx-container``), the raw TeX delimiters ``\\(`` / ``\\[`` still visible in the
text, the ``$`` signs left in the prose (outside code: a sign of a ``$$`` display that MyST did not
parse, such as one not set off by blank lines; reported, not counted as a failure), and the
requests that were blocked or failed. Exit status 1 if any page has maths left
untypeset, a blocked or failed request, or a JavaScript error. ``--png`` saves a screenshot of the
``--shot`` page.

Not a CI test: CI's machine need not have Chromium (tests/test_html.py checks the same thing
statically: nothing a page loads lies outside the build).
"""
import argparse
import shutil
import sys
from pathlib import Path

BOOK = Path(__file__).resolve().parent
DEFAULT_HTML = BOOK / "_build" / "html"

# Jupyter Book 1 writes sphinx-thebe's inline configuration twice into every page; the second
# copy fails to redeclare a constant. Harmless (thebe is off: no launch button loads it).
KNOWN_JS_ERRORS = ("Identifier 'THEBE_JS_URL' has already been declared",)

# Runs in the page: wait for MathJax (if the page loads it), then count.
COUNT_JS = """async () => {
  const mj = window.MathJax;
  let state = 'no MathJax';
  if (mj && mj.startup && mj.startup.promise) {
    await mj.startup.promise;
    state = 'typeset';
  } else if (document.querySelector('script[src*="mathjax"]')) {
    state = 'MathJax did not load';
  }
  const text = document.body.innerText;
  const prose = document.body.cloneNode(true);
  prose.querySelectorAll('pre, code, script, style, mjx-container').forEach(e => e.remove());
  return {
    dollars: (prose.textContent.match(/\$/g) || []).length,
    state: state,
    math: document.querySelectorAll('span.math, div.math').length,
    rendered: document.querySelectorAll('mjx-container').length,
    errors: document.querySelectorAll('mjx-merror').length,
    raw: (text.match(/\\\\\\(|\\\\\\[/g) || []).length,
  };
}"""


def check(html_dir, pages=None, shot=None, png=None, out=print):
    """Return the number of problems found (see the module docstring)."""
    from playwright.sync_api import sync_playwright

    html_dir = Path(html_dir).resolve()
    if pages:
        paths = [html_dir / (p if p.endswith(".html") else p + ".html") for p in pages]
    else:
        # every page but the search, the index and redirects (index.html -> intro.html)
        paths = sorted(p for p in html_dir.glob("*.html")
                       if p.name not in {"search.html", "genindex.html"}
                       and 'http-equiv="refresh"' not in p.read_text(encoding="utf-8").lower())
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise SystemExit("no chromium on PATH (Debian: apt-get install -y chromium)")
    problems = 0
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1100, "height": 1400})
        blocked, failed, errors = [], [], []

        def route(r):
            if r.request.url.startswith("file://"):
                r.continue_()
            else:
                blocked.append(r.request.url)
                r.abort()

        page.route("**/*", route)
        page.on("requestfailed", lambda req: failed.append(req.url))
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        out(f"{'page':28} {'math':>5} {'typeset':>7} {'raw':>4} {'merror':>6} {'$':>3}  MathJax")
        for path in paths:
            blocked.clear(), failed.clear(), errors.clear()
            page.goto(path.as_uri(), wait_until="load")
            counts = page.evaluate(COUNT_JS)
            page.wait_for_timeout(100)
            known = [m for m in errors if m in KNOWN_JS_ERRORS]
            js_errors = [m for m in errors if m not in KNOWN_JS_ERRORS]
            bad = counts["rendered"] < counts["math"] or counts["raw"] or counts["errors"] \
                or blocked or failed or js_errors
            problems += bool(bad)
            out(f"{path.stem:28} {counts['math']:5} {counts['rendered']:7} {counts['raw']:4} "
                f"{counts['errors']:6} {counts['dollars']:3}  {counts['state']}")
            for url in sorted(set(blocked)):
                out(f"    blocked: {url}")
            for url in sorted(set(failed) - set(blocked)):
                out(f"    failed: {url}")
            for message in js_errors:
                out(f"    JavaScript error: {message}")
            for message in sorted(set(known)):
                out(f"    known theme error (harmless): {message}")
            if png and path.stem == shot:
                page.screenshot(path=str(png), full_page=False)
                out(f"    screenshot: {png}")
        browser.close()
    return problems


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--html", type=Path, default=DEFAULT_HTML,
                        help="the built book (default: book/_build/html)")
    parser.add_argument("pages", nargs="*", help="page names (default: all)")
    parser.add_argument("--shot", default="03_linear_gaussian", help="page to screenshot")
    parser.add_argument("--png", type=Path, help="write the screenshot here")
    args = parser.parse_args(argv)
    problems = check(args.html, args.pages, args.shot, args.png)
    print(f"{problems} page(s) with problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
