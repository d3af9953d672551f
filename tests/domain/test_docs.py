"""The examples of docs/domain.md and of the domain and env docstrings still run."""

import doctest
from pathlib import Path

import modarb.env

DOCS = Path(__file__).resolve().parents[2] / "docs" / "domain.md"


def test_domain_doc_examples():
    result = doctest.testfile(str(DOCS), module_relative=False, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_env_docstring_example():
    result = doctest.testmod(modarb.env)
    assert result.attempted > 0 and result.failed == 0
