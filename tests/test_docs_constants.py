"""A number the docs give for a named constant, as "(0.45, `look.WING_TRANSLUCENCY`)" or
"`assets.flowers.FOOT_LIGHT` = 0.45", is the constant's value in the code."""

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
QUOTED = [re.compile(r"\((?P<value>-?[0-9][0-9.e-]*), `(?P<name>[a-z_.]+\.[A-Z][A-Z0-9_]+)`\)"),
          re.compile(r"`(?P<name>[a-z_.]+\.[A-Z][A-Z0-9_]+)` = (?P<value>-?[0-9][0-9.e-]*[0-9])")]
PACKAGES = ("warpfly.render.", "warpfly.", "warpfly.kernels.")  # where a doc's short module name may live


def quotes() -> list[tuple[str, str, str]]:
    found = []
    for doc in sorted([*ROOT.glob("docs/*.md"), ROOT / "README.md"]):
        for pattern in QUOTED:
            found += [(doc.name, m["name"], m["value"]) for m in pattern.finditer(doc.read_text())]
    return found


def resolve(name: str):
    module, _, const = name.rpartition(".")
    for prefix in PACKAGES:
        try:
            return getattr(importlib.import_module(prefix + module), const)
        except (ImportError, AttributeError):
            continue
    raise LookupError(name)


def test_the_docs_quote_constants():
    assert len(quotes()) >= 2


@pytest.mark.parametrize("doc, name, value", quotes())
def test_a_quoted_constant_is_the_code_s(doc, name, value):
    assert resolve(name) == pytest.approx(float(value)), (doc, name)
