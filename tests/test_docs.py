"""The docs: README size, links that resolve, and the product's own words.

Fast and without jax: it reads tracked files through `git ls-files`.
"""

import pathlib
import re
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
README_LIMIT = 15_000
# Markdown links and images: [text](target) or ![alt](target).
_LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
# Spelled apart so that this file passes its own checks.
_STEM = 'sess' + 'ion'
_WORD = re.compile(rf'\b{_STEM}s?\b', re.IGNORECASE)


def _tracked() -> list[str]:
  try:
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, check=True,
                         capture_output=True).stdout
  except (OSError, subprocess.CalledProcessError):
    pytest.skip('not a git checkout')
  return [p for p in out.decode().split('\0') if p]


def _text(path: pathlib.Path) -> str | None:
  data = path.read_bytes()
  if b'\0' in data[:8000]:  # binary, as git grep -I skips it
    return None
  return data.decode('utf-8', errors='replace')


def test_readme_is_at_most_15_kb():
  assert (REPO / 'README.md').stat().st_size <= README_LIMIT


def test_every_relative_link_in_readme_and_docs_resolves():
  tracked = set(_tracked())
  pages = ['README.md'] + sorted(p for p in tracked
                                 if re.fullmatch(r'docs/[^/]+\.md', p))
  broken = []
  for page in pages:
    text = (REPO / page).read_text()
    # Code spans and blocks are not links.
    text = re.sub(r'```.*?```', '', text, flags=re.DOTALL)
    text = re.sub(r'`[^`\n]*`', '', text)
    for target in _LINK.findall(text):
      if re.match(r'[a-z][a-z0-9+.-]*:', target) or target.startswith('#'):
        continue  # a URL or an anchor on the same page
      path = target.split('#', 1)[0]
      resolved = (REPO / page).parent / path
      rel = resolved.resolve().relative_to(REPO.resolve()).as_posix()
      if rel not in tracked:
        broken.append(f'{page}: {target}')
  assert not broken, broken


def test_no_tracked_text_names_the_word():
  hits = []
  for name in _tracked():
    path = REPO / name
    if not path.is_file():
      continue
    text = _text(path)
    if text is None:
      continue
    for number, line in enumerate(text.splitlines(), 1):
      if _WORD.search(line):
        hits.append(f'{name}:{number}: {line.strip()[:80]}')
  assert not hits, hits


def test_no_tracked_file_name_holds_the_word():
  assert not [n for n in _tracked() if _STEM in n.lower()]
