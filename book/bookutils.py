"""What the book's scripts share: where the notebooks live, solution regions, the table of
contents, and the hygiene rules every notebook must follow.

Used by ``make_chapters.py``, ``execute.py``, ``build_html.py`` and ``tests/test_book.py``.
Needs ``nbformat`` (part of the ``book`` extra).
"""
import copy
import hashlib
import json
import os
import re
import time
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parent.parent
BOOK = REPO / "book"
SOLUTIONS = REPO / "solutions"
CHAPTERS = REPO / "chapters"

NOTEBOOK_NAME = re.compile(r"^(\d\d)_[A-Za-z0-9_]+\.ipynb$")
BEGIN = re.compile(r"^([ \t]*)### BEGIN SOLUTION[ \t]*$")
END = re.compile(r"^[ \t]*### END SOLUTION[ \t]*$")
STUB = ("# YOUR CODE HERE", "raise NotImplementedError()")
TEXT_STUB = "YOUR ANSWER HERE"  # a written answer's region in a chapter (nbgrader's text stub)
# a written answer graded by hand (book/grading.py): a markdown cell with this line and a solution region
ANSWER_MARK = re.compile(r"^<!-- graded by hand: ([A-Za-z_]\w*) -->[ \t]*$", re.M)

# Parts of the book by chapter number; the front matter (notation) comes first.
PARTS = [
    ("Part I: 2D toy problems", range(0, 10)),
    ("Part II: the 7-DoF arm", range(10, 100)),
]
FRONT_MATTER = ["notation"]

# The first line of every check cell (the same text as minigps_book.CHECK_LABEL, test-enforced).
CHECK_LABEL = ("# CHECK: the output stored below is what a correct solution prints; "
               "run this cell to check yours.")
CHECK_CALL = re.compile(r"^[ \t]*check\(", re.MULTILINE)

RAISES_MARKERS = ("NBVAL_RAISES_EXCEPTION",)
RAISES_TAGS = ("raises-exception", "nbval-raises-exception")


def list_notebooks(folder):
    """The ``NN_name.ipynb`` notebooks in ``folder``, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and NOTEBOOK_NAME.match(p.name))


def read(path):
    with open(path, encoding="utf-8") as f:
        return nbformat.read(f, as_version=4)


def dumps(nb):
    """Stable JSON text of a notebook (nbformat's: sorted keys, one-space indent, final newline)."""
    text = nbformat.writes(nb)
    return text if text.endswith("\n") else text + "\n"


def write(nb, path):
    write_text(path, dumps(nb))


def write_text(path, text):
    """Write ``text`` to ``path`` through a temporary file in the same folder, so that a crash or a
    full disk never leaves half a notebook behind."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class SolutionMarkerError(ValueError):
    """Unbalanced or nested ``### BEGIN SOLUTION`` / ``### END SOLUTION`` lines."""


def solution_regions(source):
    """List of (begin_line, end_line, indent) of the solution regions of a cell's source.

    Line numbers count from 0. Raises SolutionMarkerError on unbalanced or nested markers.
    """
    regions, begin, indent = [], None, ""
    for i, line in enumerate(source.splitlines()):
        m = BEGIN.match(line)
        if m:
            if begin is not None:
                raise SolutionMarkerError(
                    f"line {i + 1}: BEGIN SOLUTION inside the region opened on line {begin + 1}")
            begin, indent = i, m.group(1)
        elif END.match(line):
            if begin is None:
                raise SolutionMarkerError(f"line {i + 1}: END SOLUTION without BEGIN SOLUTION")
            regions.append((begin, i, indent))
            begin = None
    if begin is not None:
        raise SolutionMarkerError(f"line {begin + 1}: BEGIN SOLUTION is never closed")
    return regions


def strip_solutions(source, text=False):
    """Replace each solution region (markers included) by the stub, keeping the BEGIN line's
    indentation: the code stub, or with ``text`` (a markdown cell's written answer) TEXT_STUB.
    Returns (new_source, number_of_regions)."""
    regions = solution_regions(source)
    if not regions:
        return source, 0
    lines = source.splitlines(keepends=True)
    out, pos = [], 0
    for begin, end, indent in regions:
        out.extend(lines[pos:begin])
        newline = "\n" if lines[end].endswith("\n") else ""
        stub = f"{indent}{TEXT_STUB}" if text else f"{indent}{STUB[0]}\n{indent}{STUB[1]}"
        out.append(stub + newline)
        pos = end + 1
    out.extend(lines[pos:])
    return "".join(out), len(regions)


def make_chapter(solution_nb):
    """The student version of a solution notebook: a deep copy whose code cells have their
    solution regions replaced by stubs, and whose written answers (markdown cells with an
    ``ANSWER_MARK`` line, book/grading.py) have their regions replaced by TEXT_STUB (other markdown
    is kept as it is). Everything else (outputs, notebook and cell metadata such
    as nbgrader's, ids) is kept, and the notebook's metadata gets ``minigps.sources_sha256``, the
    hash of the generated sources (see :func:`sources_hash`), so that a later run can tell a
    chapter it generated from one somebody edited."""
    nb = copy.deepcopy(solution_nb)
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code" and not (cell.cell_type == "markdown" and ANSWER_MARK.search(cell.source)):
            continue
        try:
            cell.source, _ = strip_solutions(cell.source, text=cell.cell_type == "markdown")
        except SolutionMarkerError as exc:
            raise SolutionMarkerError(f"cell {index + 1}: {exc}") from None
    stamp(nb)
    return nb


# ---------------------------------------------------------------------------------------------
# "changed since generated": what counts as somebody's work

STAMP_KEY = "minigps"


def merge_streams(outputs):
    """The outputs with each run of consecutive stream outputs of one name (stdout, stderr) merged
    into one: the kernel may flush a print's text and its newline as two messages, more often on a
    loaded machine, so a cell's stored outputs would otherwise depend on the load. Nothing is
    reordered: a stream after a figure stays after it. Returns a new list; the inputs are not changed."""
    merged = []
    for output in outputs:
        if (output.get("output_type") == "stream" and merged and merged[-1].get("output_type") == "stream"
                and merged[-1].get("name") == output.get("name")):
            merged[-1] = copy.deepcopy(merged[-1])
            merged[-1]["text"] = merged[-1]["text"] + output["text"]
        else:
            merged.append(output)
    return merged


def sources_hash(nb):
    """SHA-256 of what a person writes in a notebook: the kind and source of every cell, in order.

    Outputs, execution counts, cell ids and metadata (all of which Jupyter changes on a run or a
    save) do not enter it; an edited, added, deleted or moved cell does."""
    cells = [[cell.get("cell_type"), cell.get("source", "")] for cell in nb.get("cells", [])]
    text = json.dumps(cells, ensure_ascii=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def stamp(nb):
    """Record ``sources_hash(nb)`` in the notebook's metadata (``minigps.sources_sha256``)."""
    nb.metadata[STAMP_KEY] = {"sources_sha256": sources_hash(nb)}
    return nb


def stored_hash(nb):
    """The hash :func:`stamp` stored, or None."""
    entry = nb.get("metadata", {}).get(STAMP_KEY, {})
    return entry.get("sources_sha256") if isinstance(entry, dict) else None


def edited_since_generated(path, new_nb=None):
    """Whether the notebook at ``path`` holds somebody's work that writing over it would lose.

    False if the file is missing, unreadable as nothing else, or its sources are those it was
    generated with (the stored hash) or those ``new_nb`` (what would be written now) has. A
    notebook without a stored hash counts as edited unless its sources equal ``new_nb``'s."""
    path = Path(path)
    if not path.exists():
        return False
    try:
        old = read(path)
    except Exception:  # noqa: BLE001 - unreadable JSON is somebody's (broken) work too
        return True
    now = sources_hash(old)
    if now == stored_hash(old):
        return False
    return new_nb is None or now != sources_hash(new_nb)


def backup_path(path, when=None):
    """Where a forced write keeps the old file: next to it, ``NN_name.backup-YYYYmmdd-HHMMSS.ipynb``
    (a name the book's scripts do not pick up as a notebook). Never an existing file."""
    path = Path(path)
    when = time.strftime("%Y%m%d-%H%M%S", time.localtime(when))
    candidate = path.with_name(f"{path.stem}.backup-{when}{path.suffix}")
    n = 1
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}.backup-{when}-{n}{path.suffix}")
    return candidate


def keep_backup(path):
    """Copy ``path`` to :func:`backup_path` and return the copy's path."""
    path = Path(path)
    target = backup_path(path)
    target.write_bytes(path.read_bytes())
    return target


def chapter_path(solution_path, chapters=CHAPTERS):
    return Path(chapters) / Path(solution_path).name


def chapter_number(name):
    return int(Path(name).name[:2])


def toc_text(names):
    """The jb-book ``_toc.yml`` for the notebooks ``names`` (file names or stems)."""
    stems = sorted(Path(n).stem for n in names)
    lines = [
        "# Table of contents of the minigps book (Jupyter Book 1, jb-book format).",
        "# Generated by book/make_chapters.py from the notebooks in solutions/: do not edit.",
        "format: jb-book",
        "root: intro",
        "parts:",
        "  - caption: Front matter",
        "    chapters:",
    ]
    lines += [f"      - file: {page}" for page in FRONT_MATTER]
    for caption, numbers in PARTS:
        members = [s for s in stems if chapter_number(s) in numbers]
        if members:
            lines += [f"  - caption: \"{caption}\"", "    chapters:"]
            lines += [f"      - file: {s}" for s in members]
    return "\n".join(lines) + "\n"


def is_check_cell(cell):
    """A code cell that calls minigps_book's ``check(...)`` (at the start of a line)."""
    return cell.get("cell_type") == "code" and bool(CHECK_CALL.search(cell.get("source", "")))


def _cell_marked_raises(cell):
    tags = cell.get("metadata", {}).get("tags", [])
    if any(t in tags for t in RAISES_TAGS):
        return True
    for line in cell.source.splitlines():
        line = line.strip()
        if line.startswith("#") and line.lstrip("#").strip() in RAISES_MARKERS:
            return True
    return False


_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]{6,}>")


def _output_texts(output):
    if output.get("output_type") == "stream":
        yield output.get("text", "")
    for mime, value in output.get("data", {}).items():
        if mime.startswith("text/"):
            yield value if isinstance(value, str) else "".join(value)


_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+([\w.]+)[ \t]+import[ \t]+(\([^)]*\)|[^#\n]*)|import[ \t]+([^#\n]*))", re.M)
_ATTRIBUTE = re.compile(r"(?<![\w.])[A-Za-z]\w*(?:\.\w+)*\.(_[A-Za-z0-9]\w*)")
_PRIVATE = re.compile(r"^_[A-Za-z0-9]\w*$")


def _private_names(source):
    """The private names ``source`` reaches: module path parts and imported names with one leading
    underscore (``from a._b import c``, ``from a import _b``, ``import a._b``) and attributes
    (``env._x``); dunder names (``__version__``) are public. Strings and comments are skipped."""
    code = re.sub(r"#[^\n]*", "", re.sub(r"(\"\"\"|\'\'\')[\s\S]*?\1|\"[^\"\n]*\"|'[^'\n]*'", "\"\"", source))
    for m in _IMPORT.finditer(code):
        module, names, plain = m.groups()
        parts = (module or "").split(".") + re.split(r"[\s,()]+|\bas\b|\.", names or plain or "")
        yield from (p for p in parts if _PRIVATE.match(p))
    for m in _ATTRIBUTE.finditer(code):
        yield m.group(1)


def hygiene_problems(nb, role):
    """Ways ``nb`` breaks the book's notebook rules; ``role`` is "solution" or "chapter".

    Both: python3 kernelspec, a markdown ``# Title`` first cell, no empty code cells, every check
    cell starting with ``CHECK_LABEL``, no SVG outputs, no stderr output, no memory addresses in
    outputs, no private name in the code (an imported module or name, or an attribute, whose name
    starts with one underscore). Solutions also: code cells executed in order 1..N, no error outputs except in cells marked to raise, at least one solution region,
    every region inside a function (indented), so that the chapter still runs top to bottom.
    Chapters: no solution markers left.
    """
    problems = []
    kernel = nb.metadata.get("kernelspec", {}).get("name")
    if kernel != "python3":
        problems.append(f"kernelspec is {kernel!r}, not 'python3'")
    cells = nb.cells
    if not cells or cells[0].cell_type != "markdown" or \
            not re.match(r"# \S", cells[0].source.lstrip("\n").split("\n", 1)[0]):
        problems.append("the first cell must be markdown starting with a '# Title' line")
    code = [c for c in cells if c.cell_type == "code"]
    regions = 0
    for number, cell in enumerate(cells, start=1):
        if cell.cell_type == "markdown" and role == "chapter" and ANSWER_MARK.search(cell.source):
            try:
                if solution_regions(cell.source):
                    problems.append(f"cell {number}: a written answer's solution markers left in a chapter")
            except SolutionMarkerError as exc:
                problems.append(f"cell {number}: {exc}")
        if cell.cell_type != "code":
            continue
        where = f"cell {number}"
        if not cell.source.strip():
            problems.append(f"{where}: empty code cell (delete it)")
        private = sorted(set(_private_names(cell.source)))
        if private:
            problems.append(f"{where}: reaches a private name ({', '.join(private)}); use the public API")
        if is_check_cell(cell) and cell.source.split("\n", 1)[0] != CHECK_LABEL:
            problems.append(f"{where}: a check cell must start with the line {CHECK_LABEL!r} "
                            "(run book/label_checks.py)")
        for output in cell.get("outputs", []):
            kind = output.get("output_type")
            if "image/svg+xml" in output.get("data", {}):
                problems.append(f"{where}: SVG output (store figures as PNG)")
            if kind == "stream" and output.get("name") == "stderr":
                problems.append(f"{where}: output on stderr (a warning?)")
            if kind == "error" and not _cell_marked_raises(cell):
                problems.append(f"{where}: error output {output.get('ename')}")
            if any(_ADDRESS.search(t) for t in _output_texts(output)):
                problems.append(f"{where}: a memory address in the output (changes every run)")
        try:
            found = solution_regions(cell.source)
        except SolutionMarkerError as exc:
            problems.append(f"{where}: {exc}")
            continue
        if role == "chapter" and found:
            problems.append(f"{where}: solution markers left in a chapter")
        regions += len(found)
        if role == "solution":
            for begin, _, indent in found:
                if not indent:
                    problems.append(
                        f"{where}: the solution region on line {begin + 1} is at top level; put "
                        "it inside a function so the chapter's NotImplementedError is caught by "
                        "its check cell")
    if role == "solution":
        counts = [c.get("execution_count") for c in code if c.source.strip()]
        if counts != list(range(1, len(counts) + 1)):
            problems.append(f"code cells are not executed in order 1..N (execution counts "
                            f"{counts[:12]}{' ...' if len(counts) > 12 else ''}): run "
                            "book/execute.py")
        if regions == 0:
            problems.append("no '### BEGIN SOLUTION' / '### END SOLUTION' region: a chapter "
                            "needs at least one exercise")
    return problems


def count_solution_regions(nb):
    return sum(len(solution_regions(c.source)) for c in nb.cells if c.cell_type == "code")


def count_stubs(nb):
    return sum(c.source.count(STUB[1]) for c in nb.cells if c.cell_type == "code")
