"""The quick run's switch (tests/conftest.py) reads pytest's ``-m`` expression through
pytest's own parser; if a pytest upgrade broke that import, the quick run would
silently fall back to the full Hypothesis counts. These pin the parser's answers."""

import pytest

from conftest import _deselects_slow


@pytest.mark.parametrize("expr, quick", [
    ("", False),
    ("slow", False),
    ("not slow", True),
    ("not slow and not browser", True),
    ("not browser", False),
    ("slow or not slow", False),
    ("(not slow)", True),
])
def test_markexpr_deselects_slow(expr, quick):
    assert _deselects_slow(expr) is quick


def test_pytest_expression_parser_importable():
    # the fallback in _deselects_slow hides this failure; this test shows it
    from _pytest.mark.expression import Expression

    assert Expression.compile("not slow").evaluate(lambda name, **kw: name == "fast")
