"""docker/Dockerfile, read without a Docker engine: its steps come in an order that can work
(pip before rosdep's pip keys, the extra rosdep source before `rosdep update`), what it copies
exists and is not ignored, and every `ros2 run PACKAGE EXECUTABLE` it and the docs name is a
console script of that package."""
import ast
import fnmatch
import json
import re
import shlex
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.pure

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / 'docker' / 'Dockerfile'
ROS2_RUN = re.compile(r'ros2 run (\w+) (\w+)')


def instructions(text: str) -> list[tuple[str, str]]:
    """[(INSTRUCTION, arguments)] with continuation lines joined and comments dropped."""
    lines, current = [], ''
    for raw in text.splitlines():
        line = raw.strip()
        if not current and (not line or line.startswith('#')):
            continue
        if line.startswith('#'):
            continue
        current += ' ' + line[:-1] if line.endswith('\\') else ' ' + line
        if not line.endswith('\\'):
            lines.append(current.strip())
            current = ''
    return [(line.split(None, 1)[0].upper(), line.split(None, 1)[1]) for line in lines]


STEPS = instructions(DOCKERFILE.read_text())


def rosdep_run() -> str:
    runs = [args for kind, args in STEPS if kind == 'RUN' and 'rosdep install' in args]
    assert len(runs) == 1, 'one RUN installs the dependencies'
    return runs[0]


def console_scripts(package: str) -> set[str]:
    tree = ast.parse((REPO / 'src' / package / 'setup.py').read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', None) == 'setup')
    entry_points = ast.literal_eval(next(k.value for k in call.keywords
                                         if k.arg == 'entry_points'))
    return {line.split('=')[0].strip() for line in entry_points.get('console_scripts', [])}


def test_pip_and_the_rosdep_source_come_before_rosdep_uses_them():
    run = rosdep_run()
    pos = {what: run.find(what) for what in (
        'apt-get install -y --no-install-recommends python3-pip', 'sources.list.d/10-tactile.list',
        'rosdep update', 'rosdep install', 'export PIP_CONSTRAINT=', '> "$PIP_CONSTRAINT"')}
    assert all(p >= 0 for p in pos.values()), pos
    assert pos['apt-get install -y --no-install-recommends python3-pip'] < pos['rosdep install']
    assert pos['sources.list.d/10-tactile.list'] < pos['rosdep update'] < pos['rosdep install']
    assert pos['export PIP_CONSTRAINT='] < pos['> "$PIP_CONSTRAINT"'] < pos['rosdep install']
    kinds = [kind for kind, _ in STEPS]
    env = ' '.join(args for kind, args in STEPS if kind == 'ENV')
    assert 'PIP_BREAK_SYSTEM_PACKAGES=1' in env and kinds.index('ENV') < kinds.index('RUN')
    build = next(i for i, (kind, args) in enumerate(STEPS) if 'colcon build' in args)
    assert STEPS.index(('RUN', run)) < build


def test_the_registered_rosdep_source_is_the_copied_file():
    copies = {shlex.split(args)[-1]: shlex.split(args)[0] for kind, args in STEPS if kind == 'COPY'}
    listed = re.search(r'echo "yaml file://(\S+)"', rosdep_run()).group(1)
    assert copies[listed] == 'rosdep/tactile.yaml'
    constraints_from = re.search(r"(/\S+floor\.txt)\s+>", rosdep_run()).group(1)
    assert copies[constraints_from] == 'requirements/floor.txt'


def test_what_it_copies_exists_and_is_not_ignored():
    ignored = [line.strip() for line in
               (REPO / 'docker' / 'Dockerfile.dockerignore').read_text().splitlines()
               if line.strip() and not line.startswith('#')]
    for kind, args in STEPS:
        if kind != 'COPY':
            continue
        source = shlex.split(args)[0].rstrip('/')
        assert (REPO / source).exists(), source
        assert not any(fnmatch.fnmatch(source, pat) or source.startswith(pat + '/')
                       for pat in ignored), f'{source} is in Dockerfile.dockerignore'


def test_the_constraints_it_makes_are_the_floor_pins():
    script = re.search(r"sed -n '([^']+)'", rosdep_run()).group(1)
    out = subprocess.run(['sed', '-n', script, str(REPO / 'requirements' / 'floor.txt')],
                         capture_output=True, text=True, check=True).stdout.split()
    assert {'numpy==1.26.4', 'scipy==1.11.4', 'scikit-learn==1.4.1.post1',
            'matplotlib==3.6.3'} <= set(out)
    assert all(re.fullmatch(r'[A-Za-z][\w.-]*==[\w.+-]+', line) for line in out), out
    assert script in (REPO / 'docs' / 'ros2_install.md').read_text(), 'the docs show the same sed'


@pytest.mark.parametrize('doc', ['docker/Dockerfile', 'docker/README.md', 'docs/ros2_install.md',
                                 'docs/ros_graph.md', 'docs/tools.md'])
def test_every_ros2_run_names_a_console_script_of_its_package(doc):
    text = (REPO / doc).read_text()
    if doc == 'docker/Dockerfile':
        cmd = next(args for kind, args in STEPS if kind == 'CMD')
        text += ' '.join(json.loads(cmd))
    found = ROS2_RUN.findall(text)
    assert found
    for package, executable in found:
        assert executable in console_scripts(package), f'{doc}: ros2 run {package} {executable}'


def test_readme_points_ros_users_to_the_install_page_and_runs_no_ros2_command():
    text = (REPO / 'README.md').read_text()
    assert 'docs/ros2_install.md' in text
    assert not ROS2_RUN.search(text) and 'ros2 topic' not in text and 'ros2 param' not in text
