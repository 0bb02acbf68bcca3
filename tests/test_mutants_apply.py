"""The one-line bugs of tests/mutation still apply: each mutant's original
text occurs exactly once in its file, and the tests it names exist, so a
refactor that moves the line makes this fail instead of the mutation run."""

import pathlib

import pytest

from tests.mutation import mutants

REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('mutant', mutants.MUTANTS, ids=lambda m: m.name)
def test_mutant_applies_to_one_line_and_names_existing_tests(mutant):
  text = (REPO / mutant.path).read_text()
  assert text.count(mutant.original) == 1, mutant.name
  assert mutant.original != mutant.replacement
  for node in mutant.tests:
    path, _, name = node.partition('::')
    source = (REPO / path).read_text()
    assert f'def {name.split("[")[0]}(' in source, node
