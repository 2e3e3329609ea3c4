"""The package contract: layers depend one way, cores are pure, and a lower package never names
a higher one, not even in a string. The layers are read from pyproject.toml (import-linter)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from helpers.repo import PACKAGES, REPO, SRC

pytestmark = pytest.mark.pure

LINT_IMPORTS = Path(sys.executable).parent / 'lint-imports'
CONFIG = tomllib.loads((REPO / 'pyproject.toml').read_text())['tool']['importlinter']


def layers() -> list[set[str]]:
    """The layered contract's layers, top first, each a set of package names."""
    contract = next(c for c in CONFIG['contracts'] if c['type'] == 'layers')
    return [{name.strip() for name in re.split(r'[|:]', layer)} for layer in contract['layers']]


def lint_imports(cwd: Path, pythonpath: list[Path] | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = os.pathsep.join(map(str, pythonpath))
    return subprocess.run([str(LINT_IMPORTS), '--config', str(cwd / 'pyproject.toml'),
                           '--no-cache'], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def test_every_package_is_in_exactly_one_layer():
    placed = [name for layer in layers() for name in layer]
    assert sorted(placed) == sorted(PACKAGES) == sorted(CONFIG['root_packages'])


@pytest.mark.processes
def test_the_import_contracts_hold():
    res = lint_imports(REPO)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert 'broken' in res.stdout and ' 0 broken' in res.stdout, res.stdout[-2000:]


@pytest.mark.processes
@pytest.mark.parametrize('plant', [
    ('tactile_common/tactile_common/core/errors.py', 'import tactile_tools.plugins  # planted\n'),
    ('tactile_cs/tactile_cs/core/spec.py', 'from tactile_classify.core import dagsvm  # planted\n'),
    ('tactile_sim/tactile_sim/core/contact.py', 'import rclpy  # planted\n'),
], ids=['common->tools', 'cs->classify', 'rclpy-in-core'])
def test_a_planted_upward_or_ros_import_breaks_the_contract(tmp_path, plant):
    """The same contract on a copy of the packages with one bad import added fails, naming it."""
    roots = []
    for pkg in PACKAGES:
        shutil.copytree(SRC / pkg / pkg, tmp_path / pkg / pkg,
                        ignore=shutil.ignore_patterns('__pycache__', '*.yaml', '*.json', '*.html'))
        roots.append(tmp_path / pkg)
    target = tmp_path / plant[0]
    target.write_text(plant[1] + target.read_text())
    shutil.copy(REPO / 'pyproject.toml', tmp_path / 'pyproject.toml')
    res = lint_imports(tmp_path, roots)
    assert res.returncode != 0, res.stdout[-3000:]
    module = plant[0].split('/', 1)[1].removesuffix('.py').replace('/', '.')
    assert 'BROKEN' in res.stdout and module in res.stdout, res.stdout[-3000:]


#: text files of a package where a name could hide (code, manifests, data, pages)
TEXT_SUFFIXES = {'.py', '.xml', '.cfg', '.toml', '.yaml', '.yml', '.json', '.html', '.txt', '.md'}


def test_no_package_names_a_package_above_or_beside_it_even_in_a_string():
    """Strings included (entry-point targets, docstring examples, manifests): a package may name
    itself and the layers below it only."""
    ordered = layers()
    found = []
    for depth, layer in enumerate(ordered):
        for pkg in layer:
            banned = set().union(*ordered[:depth + 1]) - {pkg}
            if not banned:
                continue
            pattern = re.compile(r'\b(' + '|'.join(sorted(banned)) + r')\b')
            for path in sorted((SRC / pkg).rglob('*')):
                if (path.suffix not in TEXT_SUFFIXES or '.egg-info' in str(path)
                    or not path.is_file()):
                    continue
                for lineno, line in enumerate(path.read_text(errors='replace').splitlines(), 1):
                    match = pattern.search(line)
                    if match:
                        found.append(f'{path.relative_to(REPO)}:{lineno}: names {match[1]}: '
                                     f'{line.strip()[:100]}')
    assert not found, '\n'.join(found)


def test_the_package_picture_in_the_architecture_doc_is_the_import_graph():
    """docs/ARCHITECTURE.md's mermaid arrows are exactly the direct imports between packages."""
    import grimp
    text = (REPO / 'docs/ARCHITECTURE.md').read_text()
    block = text.split('```mermaid', 1)[1].split('```', 1)[0]
    drawn = set(re.findall(r'(tactile_\w+) --> (tactile_\w+)', block))
    graph = grimp.build_graph(*PACKAGES)
    actual = {(a, b) for a in PACKAGES for b in PACKAGES
              if a != b and graph.direct_import_exists(importer=a, imported=b, as_packages=True)}
    assert drawn == actual, (f'missing: {sorted(actual - drawn)}; '
                             f'not in the code: {sorted(drawn - actual)}')
