"""Where ``# fmt: skip`` may stand: the formatter is turned off only where its layout hurts.

The rule, for every ``*.py`` of ``spraysolver``, ``tests``, ``benchmarks`` and ``postprocess``:
a ``# fmt: skip`` comment must end a statement that is

1. **a kernel call or signature**: the statement calls a numba kernel (a function of
   ``spraysolver`` decorated with ``@kernel``), or is the signature of such a kernel; their
   long argument lists read best grouped by meaning (state arrays, grid, models) rather than
   one name per line; or
2. **a table**: the statement's value (an assignment, a ``return``, an expression or a
   ``pytest.mark.parametrize`` decorator) is a literal list, tuple, set or dict of at least two
   rows, each row a literal too (numbers, strings, names, nested literals; no calls), laid
   out in aligned columns.

Anything else is left to ``ruff format``.
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import spraysolver

ROOT = Path(spraysolver.__file__).resolve().parent.parent
CHECKED = ("spraysolver", "tests", "benchmarks", "postprocess")
MARKER = "# fmt: skip"


def _is_kernel_decorator(node: ast.expr) -> bool:
    target = node.func if isinstance(node, ast.Call) else node
    return isinstance(target, ast.Name) and target.id == "kernel"


def kernel_names() -> set[str]:
    """Names of the functions of ``spraysolver`` decorated with ``@kernel``."""
    names = set()
    for path in (ROOT / "spraysolver").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and any(
                _is_kernel_decorator(d) for d in node.decorator_list
            ):
                names.add(node.name)
    return names


KERNELS = kernel_names()


def _called(node: ast.AST) -> set[str]:
    out = set()
    for call in ast.walk(node):
        if isinstance(call, ast.Call):
            f = call.func
            out.add(f.id if isinstance(f, ast.Name) else getattr(f, "attr", ""))
    return out


def _literal_row(node: ast.expr) -> bool:
    if isinstance(node, ast.Constant | ast.Name | ast.Attribute):
        return True
    if isinstance(node, ast.UnaryOp):
        return _literal_row(node.operand)
    if isinstance(node, ast.BinOp):
        return _literal_row(node.left) and _literal_row(node.right)
    if isinstance(node, ast.JoinedStr):
        return True
    if isinstance(node, ast.List | ast.Tuple | ast.Set):
        return all(_literal_row(e) for e in node.elts)
    if isinstance(node, ast.Dict):
        return all(k is None or _literal_row(k) for k in node.keys) and all(
            _literal_row(v) for v in node.values
        )
    return False


def is_table(node: ast.expr | None) -> bool:
    """A literal display of at least two rows, every row a literal (rule 2)."""
    if isinstance(node, ast.List | ast.Tuple | ast.Set):
        rows = node.elts
    elif isinstance(node, ast.Dict):
        rows = node.values
    else:
        return False
    return len(rows) >= 2 and _literal_row(node)


def _statement_allowed(node: ast.AST, line: int) -> bool:
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
        header_end = node.body[0].lineno - 1
        kernel = any(_is_kernel_decorator(d) for d in node.decorator_list)
        for decorator in node.decorator_list:  # pytest.mark.parametrize(names, [rows])
            if decorator.end_lineno == line and isinstance(decorator, ast.Call):
                return any(is_table(a) for a in decorator.args)
        return kernel and line <= header_end
    if _called(node) & KERNELS:
        return True
    value = getattr(node, "value", None)
    return is_table(value)


def offending_lines(source: str) -> list[int]:
    """The lines of ``source`` whose ``# fmt: skip`` breaks the rule of the module docstring."""
    tree = ast.parse(source)
    marked = [
        tok.start[0]
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT and tok.string.strip() == MARKER
    ]
    statements = [n for n in ast.walk(tree) if isinstance(n, ast.stmt)]
    bad = []
    for line in marked:
        ending = [
            n
            for n in statements
            if n.lineno <= line <= n.end_lineno
            and (
                n.end_lineno == line
                or isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
                and line < n.body[0].lineno
            )
        ]
        # the innermost statement that ends (or whose header ends) on the marked line
        ending.sort(key=lambda n: n.end_lineno - n.lineno)
        if not ending or not _statement_allowed(ending[0], line):
            bad.append(line)
    return bad


def checked_files() -> list[Path]:
    files = []
    for folder in CHECKED:
        files.extend(sorted((ROOT / folder).rglob("*.py")))
    return files


def test_fmt_skip_only_on_kernel_calls_and_tables():
    found = []
    for path in checked_files():
        text = path.read_text(encoding="utf-8")
        if MARKER in text:
            found += [f"{path.relative_to(ROOT)}:{n}" for n in offending_lines(text)]
    assert not found, "# fmt: skip outside a kernel call or a table:\n" + "\n".join(found)


def test_the_rule_tells_a_table_and_a_kernel_call_from_other_code():
    assert "liquid_density" in KERNELS  # a kernel of materials.fuels
    table = "ROWS = [\n    (1, 2.0),\n    (2, 4.0),\n]  # fmt: skip\n"
    call = "rho = liquid_density(T,\n                     fuel)  # fmt: skip\n"
    other = "print('a',\n      'b')  # fmt: skip\n"
    rows_of_calls = "ROWS = [f(1),\n        f(2)]  # fmt: skip\n"
    assert offending_lines(table) == []
    assert offending_lines(call) == []
    assert offending_lines(other) == [2]
    assert offending_lines(rows_of_calls) == [2]
