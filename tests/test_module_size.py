"""Module size rule of docs/conventions.md ("Code layout"): no module of ``src/lasertherm`` over 600 lines
unless its docstring says why, in a paragraph that starts with ``Why this module is long:``.

Checked on the source (no data, nothing simulated). The checker's own cases are tested too, so that the
rule can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "lasertherm"

#: the most lines a module may have without a written reason.
MAX_LINES = 600
#: how the reason starts in the module docstring.
REASON = "Why this module is long:"


def size_problem(text: str, name: str) -> str | None:
    """``None`` when the module text obeys the rule, else a one-line description of what is wrong."""
    n_lines = text.count("\n") + (0 if text.endswith("\n") or not text else 1)
    if n_lines <= MAX_LINES:
        return None
    doc = ast.get_docstring(ast.parse(text)) or ""
    for paragraph in doc.split("\n\n"):
        if paragraph.strip().startswith(REASON) and len(paragraph.strip()) > len(REASON) + 20:
            return None
    return f"{name}: {n_lines} lines > {MAX_LINES} and no '{REASON} ...' paragraph in its docstring"


def test_checker_sees_long_modules_and_reasons() -> None:
    long_body = "x = 1\n" * (MAX_LINES + 1)
    assert size_problem('"""Short."""\n' + "x = 1\n" * 10, "a") is None
    assert size_problem('"""Short."""\n' + long_body, "b") is not None
    assert size_problem(f'"""Doc.\n\n{REASON}\n"""\n' + long_body, "c") is not None  # no reason given
    reason = f'"""Doc.\n\n{REASON} one state machine whose steps share private state.\n"""\n'
    assert size_problem(reason + long_body, "d") is None


def test_no_module_over_the_limit_without_a_reason() -> None:
    modules = sorted(SRC.rglob("*.py"))
    assert len(modules) > 50, "the source tree was not found"
    problems = [p for m in modules if (p := size_problem(m.read_text("utf-8"), str(m.relative_to(SRC))))]
    if problems:
        pytest.fail("; ".join(problems))
