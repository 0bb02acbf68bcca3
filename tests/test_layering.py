"""The layering contract of the import graph.

The packages stack benchmarks -> train -> mjx_scales -> envs: a module may
import its own package and those below it, never one above (the library
knows nothing of presets or the launcher, the envs nothing of the
library). And no modules import each other in a cycle, inside a package or
across. Every import counts: at module level, inside a function (deferred
for speed) or under `if TYPE_CHECKING`, since each is a dependency that
the reader of the importing module has to know about.

Inside train/ the roles stack too. The launcher and run machinery are
the top-level modules (train/*.py); train/presets/ holds one module per
method family and, in its __init__, the catalog that gathers them into the
registry; train/plots/ draws figures; train/tables/ holds the tools that
write a thesis table or set. The launcher reaches a family only through the
catalog (`from train import presets`), so no run-machinery module depends
on which families exist; a family imports from the launcher only what a
preset is made of (configs, registry, experiment, errors, run_folder,
run_state), the figures of train/plots/ and other families; nothing
imports a table tool (each is a `python -m` entry point).

The graph is read from the source with `ast`, nothing is imported, so the
check is fast and sees every branch. tests/ is outside it: tests may
import anything. This test is the layering contract that CI checks (the
environment is locked, so no import-linter: the rules fit in this file).
"""

import ast
import collections
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
# Highest first: each package may import those after it.
LAYERS = ('benchmarks', 'train', 'mjx_scales', 'envs')

Import = collections.namedtuple('Import', 'source target path line text')


def _modules(root: pathlib.Path = REPO) -> dict[str, pathlib.Path]:
  """{dotted module name: file} of every module in LAYERS."""
  out = {}
  for package in LAYERS:
    for path in sorted((root / package).rglob('*.py')):
      parts = list(path.relative_to(root).with_suffix('').parts)
      if parts[-1] == '__init__':
        parts = parts[:-1]
      out['.'.join(parts)] = path
  return out


def _resolve(name: str, modules) -> str | None:
  """The module of ours that importing `name` loads (`a.b.c` -> the
  longest prefix that is one of ours), or None for a third-party one."""
  while name and name not in modules:
    name = name.rpartition('.')[0]
  return name or None


def imports(root: pathlib.Path = REPO) -> list[Import]:
  """Every import of one of our modules by another, with where it is."""
  modules = _modules(root)
  out = []
  for source, path in modules.items():
    package_parts = (source.split('.') if path.name == '__init__.py'
                     else source.split('.')[:-1])
    lines = path.read_text().splitlines()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
      if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
      elif isinstance(node, ast.ImportFrom):
        base = node.module or ''
        if node.level:
          parts = package_parts[:len(package_parts) - (node.level - 1)]
          base = '.'.join(parts + ([node.module] if node.module else []))
        # `from a import b` loads a.b where b is a module, else a.
        names = [f'{base}.{alias.name}'
                 if f'{base}.{alias.name}' in modules else base
                 for alias in node.names]
      else:
        continue
      for name in names:
        target = _resolve(name, modules)
        if target is not None and target != source:
          out.append(Import(source, target, path.relative_to(root),
                            node.lineno, lines[node.lineno - 1].strip()))
  return out


def _layer(module: str) -> int:
  return LAYERS.index(module.split('.')[0])


def upward_imports(edges: list[Import]) -> list[Import]:
  return [e for e in edges if _layer(e.target) < _layer(e.source)]


def cycles(edges: list[Import]) -> list[tuple[set[str], list[Import]]]:
  """(modules, one cycle of imports among them) per strongly connected
  group of modules that import each other."""
  graph = collections.defaultdict(dict)
  for e in edges:
    graph[e.source].setdefault(e.target, e)
  # Tarjan's strongly connected components, iteratively.
  index, low, on_stack, stack, groups = {}, {}, set(), [], []
  for start in sorted(graph):
    if start in index:
      continue
    work = [(start, iter(sorted(graph[start])))]
    index[start] = low[start] = len(index)
    stack.append(start)
    on_stack.add(start)
    while work:
      node, children = work[-1]
      child = next(children, None)
      if child is not None:
        if child not in index:
          index[child] = low[child] = len(index)
          stack.append(child)
          on_stack.add(child)
          work.append((child, iter(sorted(graph.get(child, {})))))
        elif child in on_stack:
          low[node] = min(low[node], index[child])
        continue
      work.pop()
      if work:
        low[work[-1][0]] = min(low[work[-1][0]], low[node])
      if low[node] == index[node]:
        group = set()
        while True:
          member = stack.pop()
          on_stack.discard(member)
          group.add(member)
          if member == node:
            break
        if len(group) > 1:
          groups.append(group)
  out = []
  for group in groups:
    # The shortest way back to the group's first module, by breadth first.
    first = min(group)
    parent = {first: None}
    queue = collections.deque([first])
    found = None
    while queue and found is None:
      node = queue.popleft()
      for child in sorted(graph[node]):
        if child not in group:
          continue
        if child == first:
          found = node
          break
        if child not in parent:
          parent[child] = node
          queue.append(child)
    path = [graph[found][first]]
    while parent[path[-1].source] is not None:
      source = path[-1].source
      path.append(graph[parent[source]][source])
    out.append((group, path[::-1]))
  return out


CATALOG = 'train.presets'
# What a family may import from the launcher's top level.
PRESET_PARTS = frozenset(f'train.{name}' for name in (
    'configs', 'registry', 'experiment', 'errors', 'run_folder', 'run_state'))


def _role(module: str) -> str:
  """'launcher' (train/*.py), 'catalog', 'family', 'plots', 'tables', or
  'other' (not in train/)."""
  parts = module.split('.')
  if parts[0] != 'train':
    return 'other'
  if len(parts) == 1:
    return 'launcher'
  if parts[1] == 'presets':
    return 'catalog' if len(parts) == 2 else 'family'
  if parts[1] in ('plots', 'tables'):
    return parts[1]
  return 'launcher'


def launcher_imports_of_a_family(edges: list[Import]) -> list[Import]:
  """Imports of a family module by the launcher, past the catalog."""
  return [e for e in edges
          if _role(e.source) == 'launcher' and _role(e.target) == 'family']


def family_imports_outside_a_preset(edges: list[Import]) -> list[Import]:
  """Imports by a family of train/ modules that are not what a preset is
  made of."""
  return [e for e in edges
          if _role(e.source) == 'family' and _role(e.target) != 'other'
          and not (e.target in PRESET_PARTS
                   or _role(e.target) in ('family', 'plots'))]


def imports_of_a_table_tool(edges: list[Import]) -> list[Import]:
  return [e for e in edges if _role(e.target) == 'tables']


def _describe(e: Import) -> str:
  return f'  {e.path}:{e.line}: {e.source} -> {e.target}   ({e.text})'


def test_no_package_imports_a_package_above_it():
  bad = upward_imports(imports())
  if bad:
    pytest.fail('the layering is ' + ' -> '.join(LAYERS) + '; these imports '
                'go upward (move what they need down, or the importer up):\n'
                + '\n'.join(map(_describe, bad)), pytrace=False)


def test_no_modules_import_each_other_in_a_cycle():
  found = cycles(imports())
  if found:
    pytest.fail('import cycles (move the shared piece into a module below '
                'both):\n' + '\n\n'.join(
                    f'{len(group)} modules in one loop '
                    f'({", ".join(sorted(group))}), e.g.:\n'
                    + '\n'.join(map(_describe, cycle))
                    for group, cycle in found), pytrace=False)


def test_the_launcher_reaches_a_family_only_through_the_catalog():
  edges = imports()
  # Not vacuous: the catalog imports every family module.
  families = {m for m in _modules() if _role(m) == 'family'}
  assert {'train.presets.goal', 'train.presets.start'} <= families
  assert families - {'train.presets.on_policy'} <= {
      e.target for e in edges if e.source == CATALOG}
  bad = launcher_imports_of_a_family(edges)
  if bad:
    pytest.fail('train/*.py reaches the method families only through '
                f'{CATALOG} (`from train import presets`, then '
                '`presets.goal...`); these import a family module:\n'
                + '\n'.join(map(_describe, bad)), pytrace=False)


def test_a_family_imports_only_what_a_preset_is_made_of():
  bad = family_imports_outside_a_preset(imports())
  if bad:
    pytest.fail('a family (train/presets/*.py) imports from train/ only '
                + ', '.join(sorted(PRESET_PARTS)) + ', train/plots/ and '
                'other families; these import more:\n'
                + '\n'.join(map(_describe, bad)), pytrace=False)


def test_nothing_imports_a_table_tool():
  bad = imports_of_a_table_tool(imports())
  if bad:
    pytest.fail('train/tables/ holds `python -m` tools that nothing '
                'imports (move what is shared into train/):\n'
                + '\n'.join(map(_describe, bad)), pytrace=False)


def test_the_role_checks_see_what_they_must(tmp_path):
  """On a tree of its own: the launcher importing a family directly, a
  family importing the runner, and an import of a table tool are each
  found; the same modules through the catalog are not."""
  for package, files in {
      'train': {'__init__.py': '', 'configs.py': '', 'runner.py': '',
                'cli.py': 'from train import presets\n'
                          'def f():\n  from train.presets import goal\n',
                'compare.py': 'from train.tables import table\n'},
      'train/presets': {'__init__.py': 'from train.presets import goal\n',
                        'goal.py': 'from train import configs, runner\n'
                                   'from train.plots import curve\n'},
      'train/plots': {'__init__.py': '', 'curve.py': ''},
      'train/tables': {'__init__.py': '', 'table.py': ''}}.items():
    (tmp_path / package).mkdir()
    for name, text in files.items():
      (tmp_path / package / name).write_text(text)
  edges = imports(tmp_path)
  assert [(e.source, e.target, str(e.path), e.line)
          for e in launcher_imports_of_a_family(edges)] == [
              ('train.cli', 'train.presets.goal', 'train/cli.py', 3)]
  assert [(e.source, e.target) for e in
          family_imports_outside_a_preset(edges)] == [
              ('train.presets.goal', 'train.runner')]
  assert [(e.source, e.target) for e in imports_of_a_table_tool(edges)] == [
      ('train.compare', 'train.tables.table')]


def test_the_check_sees_what_it_must(tmp_path):
  """On a tree of its own: an upward import and a cycle, both deferred into
  functions, are found and named with file and line."""
  for package, files in {
      'envs': {'__init__.py': '', 'a.py': 'def f():\n  import mjx_scales.b\n'},
      'mjx_scales': {'__init__.py': '', 'b.py': 'from . import c\n',
                     'c.py': 'def g():\n  from mjx_scales import b\n'},
      'train': {'__init__.py': 'from train import d as _\n', 'd.py': ''},
      'benchmarks': {'__init__.py': ''}}.items():
    (tmp_path / package).mkdir()
    for name, text in files.items():
      (tmp_path / package / name).write_text(text)
  edges = imports(tmp_path)
  assert [(e.source, e.target, str(e.path), e.line)
          for e in upward_imports(edges)] == [
              ('envs.a', 'mjx_scales.b', 'envs/a.py', 2)]
  ((group, cycle),) = cycles(edges)
  assert group == {'mjx_scales.b', 'mjx_scales.c'}
  assert {(e.source, e.target) for e in cycle} == {
      ('mjx_scales.b', 'mjx_scales.c'), ('mjx_scales.c', 'mjx_scales.b')}
  assert 'mjx_scales/c.py:2: mjx_scales.c -> mjx_scales.b' in '\n'.join(
      map(_describe, cycle))
