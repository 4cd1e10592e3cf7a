"""minigps stays small enough to read in an afternoon: at most 1,650 lines of code (docstrings,
comments and blank lines not counted).

The cap was 1,500 for Part I's algorithm; issue 8 (every public function checks its input and names
the bad argument, one interface for both loops) took the library to ~1,550, and Part II's cost terms
(waypoint, wrist spin) add a few dozen more. Raise it again only with a reason written here."""
import ast
import pathlib

PKG = pathlib.Path(__file__).resolve().parents[1] / "minigps"


def code_lines(path):
    src = path.read_text()
    doc = set()
    for node in ast.walk(ast.parse(src)):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and \
                isinstance(getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
            doc.update(range(body[0].lineno, body[0].end_lineno + 1))
    return sum(1 for i, line in enumerate(src.splitlines(), 1)
               if line.strip() and not line.strip().startswith("#") and i not in doc)


def test_library_is_at_most_1650_lines_of_code():
    counts = {p.name: code_lines(p) for p in sorted(PKG.glob("*.py"))}
    print(counts, "total", sum(counts.values()))
    assert sum(counts.values()) <= 1650


def test_the_counter_ignores_docstrings_and_comments(tmp_path):
    f = tmp_path / "m.py"
    f.write_text('"""doc\nstring"""\n# comment\n\ndef g():\n    """doc"""\n    return 1\n')
    assert code_lines(f) == 2
