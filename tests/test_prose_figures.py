"""Every figure the prose of a solutions notebook states is one the notebook shows (issue 10).

A *figure* is a number in a markdown cell (``14``, ``0.12``, ``4/5``, ``1,518``, ``-577``,
``97 %``) outside ``$...$`` / ``$$...$$`` maths, inline code, code blocks, HTML tags and URLs
(link targets). Not figures: heading and list numbering (``## 3.``, ``1. ``), cross-references
(``chapter 06``, ``§4``, ``Section 4``, ``Table 2``, ``Figure 1``, ``Algorithm 1``, ``equation 3``),
and numbers glued to letters (``2D``, ``PR2``, ``float64``, ``1st``) except units (``3x``,
``12 ms``). Each figure must be

(a) in the notebook's own outputs (stream, text/plain, text/markdown), after normalising thousands
    separators and the sign; the prose may round a printed number (printed ``0.1234``, prose
    ``0.12``) but never state more digits than printed; ``k/n`` must be printed as ``k/n``; a
    percentage matches a printed ``97`` or ``0.97``; or a value of a stored study the notebook
    loads (``stored("NAME")`` -> ``results/NAME.json``), rounded as the prose rounds it; or
(b) a constant of the text declared in the notebook's metadata:
    ``metadata["minigps"]["text_constants"] = [{"figure": "2015", "why": "the paper's year"}]``
    (the paper's numbers, sizes the author chose, years). A learning-run figure never goes there.
    A declaration the prose no longer uses fails too (stale).

How it tells a learning-run figure from a constant: it does not guess. Every figure is presumed
to be a result and must be found in the outputs or stored results; the only way out is a
declaration with a reason, which a reviewer reads. (Small integers such as 2 or 5 are in almost
every output, so the guard is strong for results with several digits and for k/n, weak for
single digits.)

Also the length rule: no code cell over 40 lines, no markdown cell over 50. An exception is
declared as ``metadata["minigps"]["long_cells"] = [{"id": "<cell id>", "why": "..."}]``.

Outputs of cells marked ``# NBVAL_IGNORE_OUTPUT`` count too: the guard checks the prose against
what the book shows (the stored outputs); after a re-execution that changes such a number, it
fails. A semantic slip with a true number (the right figure attributed to the wrong quantity) is
beyond it.

The test reads the notebooks' JSON only (no execution): a notebook's prose is checked against
the outputs it was last executed with, so re-execute (book/execute.py NN) before running it.
"""
import json
import math
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SOLUTIONS = sorted((REPO / "solutions").glob("[0-9][0-9]_*.ipynb"))
RESULTS = REPO / "results"
MAX_CODE_LINES, MAX_MARKDOWN_LINES = 40, 50

# Notebooks other helpers of issue 10 are fixing in parallel (p2: 06, 07; p3: 08, 09; 10: not
# yet assigned). The integrator removes this list once their branches are merged.
OWNED_ELSEWHERE = set()  # every chapter is held to the guard

# ---------------------------------------------------------------------------------------------
# the prose: what is a figure

_STRIP = [
    re.compile(r"```.*?```", re.S),                 # fenced code
    re.compile(r"\$\$.*?\$\$", re.S),               # display maths
    re.compile(r"(?<!\\)\$.+?(?<!\\)\$", re.S),     # inline maths
    re.compile(r"`[^`]*`"),                          # inline code
    re.compile(r"<[^>]+>"),                          # HTML tags (attributes hold sizes, paths)
    re.compile(r"\]\([^)]*\)"),                      # link targets
    re.compile(r"https?://\S+"),                     # bare URLs
]
_HEADING_NUMBER = re.compile(r"^(\s*#+\s*)[\d.]+\s", re.M)
_LIST_NUMBER = re.compile(r"^(\s*)\d+[.)]\s", re.M)
_XREF = re.compile(r"(?:\b(?:[Cc]hapters?|[Ss]ections?|[Tt]ables?|[Ff]igures?|[Ff]ig\.|"
                   r"[Aa]lgorithms?|[Ee]quations?|[Ee]q\.|[Pp]arts?|[Ii]ssues?)\s*|§\s*)"
                   r"\d+(?:\.\d+)*(?:(?:\s*(?:,|and|or|-|–|to)\s*)\d+(?:\.\d+)*)*")
_UNITS = {"x", "ms", "s", "mm", "cm", "m", "kg", "k", "nats", "rad", "hz"}
# a number: thousands-grouped or plain digits, optional decimals, optional /n or %
_NUMBER = re.compile(r"(?<![\w.,/])[-−]?(\d{1,3}(?:,\d{3})+|\d+)(\.\d+)?"
                     r"(?:\s*/\s*(\d+)|\s*(%))?(?![\d])")


def prose_text(source):
    """The markdown with maths, code, tags, URLs, numbering and cross-references blanked out."""
    text = source
    for pattern in _STRIP:
        text = pattern.sub(lambda m: " " * len(m.group(0)), text)
    text = _HEADING_NUMBER.sub(lambda m: m.group(1) + " " * (len(m.group(0)) - len(m.group(1))), text)
    text = _LIST_NUMBER.sub(lambda m: " " * len(m.group(0)), text)
    return _XREF.sub(lambda m: " " * len(m.group(0)), text)


def prose_figures(source):
    """[(figure as written, position in source)] for one markdown cell."""
    text, found = prose_text(source), []
    for m in _NUMBER.finditer(text):
        after = re.match(r"[A-Za-z×]+", text[m.end():])
        if after and not m.group(3) and not m.group(4):
            if after.group(0).lower() not in _UNITS and after.group(0) != "×":
                continue                             # 2D, 1st, 64bit: words, not figures
        found.append((m.group(0).strip(), m.start()))
    return found


def normalise(figure):
    """'−1,518' -> '1518', '4 / 5' -> '4/5', '97 %' -> '97%'."""
    return re.sub(r"[\s,]", "", figure).lstrip("-−")


# ---------------------------------------------------------------------------------------------
# what the notebook shows

_OUT_NUMBER = re.compile(r"(?<![\w.])[-−]?(\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)")
_OUT_FRACTION = re.compile(r"(?<![\w.])(\d+)\s*/\s*(\d+)(?![\d.])")


class Shown:
    """The numbers a notebook shows: printed tokens (with their decimals) and fractions."""

    def __init__(self):
        self.values = []          # (abs value, decimals printed)
        self.fractions = set()

    def add_text(self, text):
        text = text.replace("−", "-")
        ungrouped = re.sub(r"(?<=\d),(?=\d{3}(?!\d))", "", text)
        for variant in {ungrouped, text.replace(",", " ")}:
            for m in _OUT_NUMBER.finditer(variant):
                self.add_value(m.group(1))
        for m in _OUT_FRACTION.finditer(ungrouped):
            self.fractions.add(f"{m.group(1)}/{m.group(2)}")

    def add_value(self, token):
        token = str(token)
        try:
            value = abs(float(token))
        except ValueError:
            return
        if not math.isfinite(value):
            return
        plain = re.fullmatch(r"-?\d+(?:\.(\d+))?", token)
        decimals = len(plain.group(1) or "") if plain else 12   # 1.2e-03 or a float from JSON
        self.values.append((value, decimals))

    def add_json(self, obj):
        if isinstance(obj, bool) or obj is None:
            return
        if isinstance(obj, (int, float)):
            self.values.append((abs(float(obj)), 0 if isinstance(obj, int) else 12))
        elif isinstance(obj, str):
            self.add_text(obj)
        elif isinstance(obj, dict):
            for v in obj.values():
                self.add_json(v)
        elif isinstance(obj, list):
            for v in obj:
                self.add_json(v)

    def has(self, figure):
        """Whether the prose figure (normalised) is shown, at the prose's rounding or finer."""
        if "/" in figure:
            return figure in self.fractions
        percent = figure.endswith("%")
        number = figure.rstrip("%")
        decimals = len(number.split(".")[1]) if "." in number else 0
        target = float(number)
        tol = 0.5 * 10.0 ** -decimals + 1e-9
        for value, printed in self.values:
            for v in ((value, value * 100) if percent else (value,)):
                if printed >= decimals and abs(v - target) <= tol:
                    return True
        return False


def shown(nb):
    s = Shown()
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                s.add_text("".join(out.get("text", "")))
            for mime in ("text/plain", "text/markdown"):
                data = out.get("data", {}).get(mime)
                if data is not None:
                    s.add_text("".join(data))
    for name in loaded_studies(nb):
        path = RESULTS / f"{name}.json"
        if path.exists():
            s.add_json(json.loads(path.read_text(encoding="utf-8")).get("runs", []))
    return s


def loaded_studies(nb):
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    return sorted(set(re.findall(r"stored\(\s*[\"'](\w+)[\"']", code)))


def declared(nb, key):
    return nb.get("metadata", {}).get("minigps", {}).get(key, [])


# ---------------------------------------------------------------------------------------------
# the checks

def unshown_figures(nb):
    """[(cell index, cell id, figure, context)] of prose figures neither shown nor declared; and the
    declared constants that are stale or have no reason."""
    s = shown(nb)
    constants = {}
    problems = []
    for entry in declared(nb, "text_constants"):
        if not str(entry.get("why", "")).strip():
            problems.append(f"text constant {entry.get('figure')!r} has no 'why'")
        constants[normalise(str(entry.get("figure", "")))] = False
    missing = []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "markdown":
            continue
        source = "".join(cell["source"])
        for figure, pos in prose_figures(source):
            key = normalise(figure)
            if key in constants:
                constants[key] = True
            elif not s.has(key):
                context = source[max(0, pos - 50):pos + len(figure) + 30].replace("\n", " ")
                missing.append((i, cell.get("id"), figure, context))
    problems += [f"text constant {k!r} is declared but the prose no longer states it"
                 for k, used in constants.items() if not used]
    return missing, problems


def long_cells(nb):
    allowed = {}
    for entry in declared(nb, "long_cells"):
        if str(entry.get("why", "")).strip():
            allowed[entry.get("id")] = entry["why"]
    found = []
    for i, cell in enumerate(nb["cells"]):
        limit = {"code": MAX_CODE_LINES, "markdown": MAX_MARKDOWN_LINES}.get(cell["cell_type"])
        if limit is None:
            continue
        n = len("".join(cell["source"]).rstrip("\n").splitlines())
        if n > limit and cell.get("id") not in allowed:
            found.append((i, cell["cell_type"], n, limit, cell.get("id")))
    return found


def _params():
    out = []
    for path in SOLUTIONS:
        marks = []
        if path.name[:2] in OWNED_ELSEWHERE:
            marks = [pytest.mark.xfail(reason="issue 10: another helper's notebook, being fixed "
                                              "on its branch", strict=False)]
        out.append(pytest.param(path, id=path.stem, marks=marks))
    return out


@pytest.mark.parametrize("path", _params())
def test_prose_figures_are_shown(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    missing, problems = unshown_figures(nb)
    lines = [f"{path.name}, cell {i} (id {cid}): figure {fig!r} is not in the outputs or stored "
             f"results (...{ctx}...)" for i, cid, fig, ctx in missing] + [f"{path.name}: {p}" for p in problems]
    assert not lines, (
        "\n".join(lines) + "\nHint: print the number in a code cell (rounded as the prose "
        "quotes it) or take it from a stored study (minigps_book.stored); only a constant of the "
        "text (the paper's figures, sizes chosen by the author, years) may be declared in "
        "metadata['minigps']['text_constants'] as {'figure': ..., 'why': ...}. Re-execute the "
        "notebook (book/execute.py NN) if its outputs are stale.")


@pytest.mark.parametrize("path", _params())
def test_cells_are_short(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    found = long_cells(nb)
    assert not found, "\n".join(
        f"{path.name}, cell {i} ({kind}, id {cid}): {n} lines, over {limit}" for i, kind, n, limit, cid
        in found) + ("\nHint: split the derivation into several cells, or move a harness into "
                     "minigps_book; an exception needs metadata['minigps']['long_cells'] = "
                     "[{'id': ..., 'why': ...}].")


# ---------------------------------------------------------------------------------------------
# the guard itself, on small cases (so that it cannot pass by finding nothing)

def _nb(markdown, printed, metadata=None):
    return {"metadata": {"minigps": metadata or {}}, "cells": [
        {"cell_type": "code", "source": "", "id": "c",
         "outputs": [{"output_type": "stream", "name": "stdout", "text": printed}]},
        {"cell_type": "markdown", "source": markdown, "id": "m"}]}


@pytest.mark.parametrize("markdown, printed, ok", [
    ("the cost fell to -1,518 nats", "cost -1518.3", True),
    ("the cost fell to -1,519", "cost -1518.3", False),
    ("it took 0.12 ms", "0.1234 ms per step", True),
    ("it took 0.123 ms", "0.12 ms per step", False),            # more digits than printed
    ("success 4/5", "successes: 4/5 [0.38-0.96]", True),
    ("success 5/5", "successes: 4/5 [0.38-0.96]", False),
    ("97 % of them", "fraction 0.97", True),
    ("a $T = 100$ step `x[37]` [link](a/1234.html) in 2D", "nothing", True),
    ("## 3. Part\n1. first; see chapter 06, §4 and Sections 2 and 3", "", True),
    ("a 3x speed-up", "ratio 2.0", False),
])
def test_guard_on_small_cases(markdown, printed, ok):
    missing, problems = unshown_figures(_nb(markdown, printed))
    assert (not missing and not problems) == ok, missing


def test_guard_declarations():
    nb = _nb("ICRA 2015", "", {"text_constants": [{"figure": "2015", "why": "the paper's year"}]})
    assert unshown_figures(nb) == ([], [])
    stale = _nb("no year", "", {"text_constants": [{"figure": "2015", "why": "the year"}]})
    assert unshown_figures(stale)[1]
    nb = _nb("x\n" * 60, "", {"long_cells": [{"id": "m", "why": "a table"}]})
    assert long_cells(nb) == [] and long_cells(_nb("x\n" * 60, ""))[0][2] == 60
