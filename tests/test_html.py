"""The offline HTML book loads nothing from outside its build.

Builds a small book (the real front matter, whose notation page is mostly maths, and one
synthetic chapter with inline, display and amsmath maths) with ``book/build_html.py`` and checks
every page: each ``<script src>``, ``<link href>``, ``<img src>``, ``<source src>``, inline
``<style>`` and every ``url(...)`` / ``@import`` of the style sheets the pages load (fonts
included) must name a file inside the build. MathJax must be the copy shipped in
``_static/mathjax/`` with its CommonHTML fonts. What a browser actually shows offline is checked by
``book/check_html.py`` (needs Chromium; not run here).
"""
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "book"))
import bookutils  # noqa: E402
import build_html  # noqa: E402

CSS_URL = re.compile(r"""url\(\s*(['"]?)([^'")]*)\1\s*\)|@import\s+(['"])([^'"]+)\3""")
# Attributes through which a page loads something (a plain <a href> is a link, not a load).
LOADS = {"script": ["src"], "link": ["href"], "img": ["src", "srcset"], "source": ["src", "srcset"],
         "video": ["src", "poster"], "audio": ["src"], "iframe": ["src"], "embed": ["src"],
         "object": ["data"], "input": ["src"]}


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.refs, self.styles, self._in_style = [], [], False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for name in LOADS.get(tag, []):
            value = attrs.get(name)
            if not value:
                continue
            if name == "srcset":
                self.refs += [(tag, part.split()[0]) for part in value.split(",") if part.strip()]
            else:
                self.refs.append((tag, value))
        if "style" in attrs and attrs["style"]:
            self.styles.append(attrs["style"])
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


def _resolve(ref, base, root):
    """The local file ``ref`` (seen in a file in folder ``base``) names, or a reason it is not
    one inside ``root``; None for references that load nothing (data: URIs, fragments)."""
    ref = ref.strip()
    if not ref or ref.startswith(("data:", "#", "about:", "javascript:")):
        return None
    parts = urlsplit(ref)
    if parts.scheme or parts.netloc:
        return f"not a local file: {ref}"
    path = (base / unquote(parts.path)).resolve()
    if not path.is_relative_to(root):
        return f"outside the build: {ref}"
    if not path.is_file():
        return f"missing: {ref}"
    return path


def css_problems(css_path, root, seen):
    """Problems of a style sheet and of the style sheets it imports (each read once)."""
    if css_path in seen:
        return []
    seen.add(css_path)
    problems = []
    text = css_path.read_text(encoding="utf-8", errors="replace")
    for m in CSS_URL.finditer(text):
        ref = m.group(2) if m.group(2) is not None else m.group(4)
        found = _resolve(ref, css_path.parent, root)
        if isinstance(found, str):
            problems.append(f"{css_path.relative_to(root)}: {found}")
        elif found is not None and found.suffix == ".css":
            problems += css_problems(found, root, seen)
    return problems


def outside_loads(html_dir):
    """Every load of every page of ``html_dir`` that is not a file inside it, as messages."""
    root = Path(html_dir).resolve()
    problems, seen = [], set()
    # the pages (not the theme's template fragments in _static/)
    pages = sorted(p for p in root.rglob("*.html") if "_static" not in p.relative_to(root).parts)
    assert pages, f"no pages in {root}"
    for page in pages:
        parser = _Refs()
        parser.feed(page.read_text(encoding="utf-8"))
        where = page.relative_to(root)
        for tag, ref in parser.refs:
            found = _resolve(ref, page.parent, root)
            if isinstance(found, str):
                problems.append(f"{where}: <{tag}> {found}")
            elif found is not None and found.suffix == ".css":
                problems += css_problems(found, root, seen)
        for style in parser.styles:
            for m in CSS_URL.finditer(style):
                ref = m.group(2) if m.group(2) is not None else m.group(4)
                found = _resolve(ref, page.parent, root)
                if isinstance(found, str):
                    problems.append(f"{where}: inline style {found}")
    return problems


def test_the_checker_finds_what_lies_outside(tmp_path):
    """The checker itself: a page loading from a CDN, from outside the folder and a missing font."""
    (tmp_path / "css").mkdir()
    (tmp_path / "css" / "a.css").write_text(
        "@font-face { src: url('../fonts/gone.woff2') format('woff2'); }\n"
        "@import 'b.css';\nbody { background: url(data:image/png;base64,AAAA); }\n")
    (tmp_path / "css" / "b.css").write_text("p { background: url(https://example.org/x.png) }\n")
    (tmp_path / "ok.js").write_text("")
    (tmp_path / "page.html").write_text(
        '<html><head><script src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js">'
        '</script><script src="ok.js?v=1"></script><link rel="stylesheet" href="css/a.css">'
        '<link rel="icon" href="//example.org/favicon.ico"><style>i { src: url("../up.woff") }'
        '</style></head><body><img src="../outside.png"><a href="https://example.org">a link'
        '</a></body></html>')
    found = outside_loads(tmp_path)
    assert found == [
        "page.html: <script> not a local file: https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js",
        "css/a.css: missing: ../fonts/gone.woff2",
        "css/b.css: not a local file: https://example.org/x.png",
        "page.html: <link> not a local file: //example.org/favicon.ico",
        "page.html: <img> outside the build: ../outside.png",
        "page.html: inline style outside the build: ../up.woff",
    ]


def maths_notebook():
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"display_name": "Python 3 (ipykernel)", "language": "python",
                                 "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.cells = [
        new_markdown_cell("# 01 Maths offline\n\nInline $\\mathbf{x}_t$ and a display\n\n"
                          "$$\\mathbf{u}_t = \\mathbf{K}_t \\mathbf{x}_t + \\mathbf{k}_t$$\n\n"
                          "\\begin{align}\n\\eta &= \\epsilon \\\\\n\\lambda &= 1\n\\end{align}\n\n"
                          "A display inside a paragraph, as the chapters write them:\n"
                          "$$p(\\mathbf{u}_t \\mid \\mathbf{x}_t), \\qquad t = 0, \\dots, T-1,$$\n"
                          "and the paragraph goes on with $\\mathbf{k}_t$."),
        new_code_cell("print(1 + 1)", execution_count=1,
                      outputs=[new_output("stream", name="stdout", text="2\n")]),
    ]
    return nb


@pytest.fixture(scope="module")
def small_book(tmp_path_factory):
    root = tmp_path_factory.mktemp("html")
    solutions = root / "solutions"
    solutions.mkdir()
    bookutils.write(maths_notebook(), solutions / "01_maths.ipynb")
    result = subprocess.run([sys.executable, str(REPO / "book" / "build_html.py"), "--out",
                             str(root), "--solutions", str(solutions), "--strict", "--quiet"],
                            capture_output=True, text=True, cwd=REPO, timeout=600)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    return root / "_build" / "html"


def test_small_book_loads_nothing_from_outside(small_book):
    assert {"intro.html", "notation.html", "01_maths.html"} <= {p.name for p in small_book.iterdir()}
    assert outside_loads(small_book) == []


def test_maths_pages_load_the_shipped_mathjax(small_book):
    for name in ["notation.html", "01_maths.html"]:
        page = _Refs()
        page.feed((small_book / name).read_text(encoding="utf-8"))
        mathjax = [ref for tag, ref in page.refs if tag == "script" and "mathjax" in ref.lower()]
        assert [urlsplit(ref).path for ref in mathjax] == ["_static/mathjax/tex-chtml.js"], name
    text = (small_book / "01_maths.html").read_text(encoding="utf-8")
    assert len(re.findall(r'class="(amsmath )?math notranslate nohighlight', text)) == 5
    # the display inside a paragraph is display maths (myst_dmath_double_inline), not "$" and
    # inline maths that swallow the rest of the paragraph
    paragraph = text[text.index("A display inside a paragraph"):]
    paragraph = paragraph[:paragraph.index("</p>")]
    assert "$" not in paragraph
    assert re.search(r'<div class="math notranslate nohighlight">\s*\\\[p\(\\mathbf\{u\}_t', paragraph)
    assert '<span class="math notranslate nohighlight">\\(\\mathbf{k}_t\\)</span>' in paragraph
    shipped = small_book / "_static" / "mathjax"
    # MathJax builds its font URLs from its own location: the CommonHTML fonts must be there,
    # and the TeX extensions it autoloads.
    fonts = list((shipped / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))
    assert len(fonts) >= 20
    assert (shipped / "input" / "tex" / "extensions" / "ams.js").is_file()
    assert (shipped / "LICENSE").is_file()
    # Not every .js file shipped is a <script> on every page (Jupyter Book's _static/ rule).
    assert text.count("_static/mathjax/") == 1


def test_stage_removes_what_is_no_longer_wanted(tmp_path):
    src = tmp_path / "src"
    (src / "_mathjax_static" / "mathjax" / "old").mkdir(parents=True)
    (src / "_mathjax_static" / "mathjax" / "old" / "x.js").write_text("")
    (src / "stale.ipynb").write_text("{}")
    solutions = tmp_path / "solutions"
    solutions.mkdir()
    bookutils.write(maths_notebook(), solutions / "01_maths.ipynb")
    assert build_html.stage(src, solutions) == ["01_maths"]
    assert not (src / "stale.ipynb").exists()
    assert not (src / "_mathjax_static" / "mathjax" / "old").exists()
    assert (src / "_mathjax_static" / "mathjax" / "tex-chtml.js").is_file()
    assert (src / "01_maths.ipynb").read_bytes() == (solutions / "01_maths.ipynb").read_bytes()
