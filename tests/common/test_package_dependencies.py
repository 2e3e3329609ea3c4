"""Every third-party import of a package is declared where ROS and pip look: its package.xml (a
rosdep key, for `rosdep install`) and its setup.py install_requires (the pip name), and nothing
is declared that the package does not import. ROS packages and the stack's own belong in
package.xml only (rosdep / colcon resolve them; PyPI has no such distributions to depend on)."""
import ast
import functools
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.pure

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / 'src'
PACKAGES = ('tactile_common', 'tactile_tools', 'tactile_sim', 'tactile_cs', 'tactile_classify',
            'tactile_driver', 'tactile_experiments', 'tactile_bringup')

# THE table: import name -> (rosdep key, pip name). Keys are ros/rosdistro's (rosdep/python.yaml)
# or, where it has none that works on Ubuntu 24.04, ours in rosdep/tactile.yaml.
THIRD_PARTY = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'sklearn': ('python3-sklearn', 'scikit-learn'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'tqdm': ('python3-tqdm', 'tqdm'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'serial': ('python3-serial', 'pyserial'),
    'aiohttp': ('python3-aiohttp', 'aiohttp'),
    'trimesh': ('python3-trimesh-pip', 'trimesh'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'numba': ('python3-numba-pip', 'numba'),
    'pywt': ('python3-pywt', 'PyWavelets'),
    'threadpoolctl': ('python3-threadpoolctl', 'threadpoolctl'),
    'mcap': ('python3-mcap-pip', 'mcap'),
    'foxglove': ('python3-foxglove-sdk-pip', 'foxglove-sdk'),
    'pydantic': ('python3-pydantic-pip', 'pydantic'),
    'distributed': ('python3-distributed-pip', 'distributed'),
}
# ROS client library and message packages: import name = ROS package name.
ROS_PACKAGES = {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs',
                'builtin_interfaces', 'rcl_interfaces', 'std_srvs'}
# the ament_python template's build requirement, in every install_requires
BUILD_REQUIRES = {'setuptools'}
OUR_ROSDEP_KEYS = set(yaml.safe_load((REPO / 'rosdep' / 'tactile.yaml').read_text()))


@functools.lru_cache(maxsize=None)
def top_level_imports(package: str) -> dict[str, str]:
    """{top-level module name: first file importing it} over src/<package>/<package>/**.py,
    absolute imports only, the standard library left out."""
    found: dict[str, str] = {}
    for path in sorted((SRC / package / package).rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top != package:
                    found.setdefault(top, str(path.relative_to(REPO)))
    return found


def package_xml_depends(package: str) -> tuple[set[str], set[str]]:
    """(run-time keys: exec_depend + depend, test_depend keys) of src/<package>/package.xml."""
    root = ET.parse(SRC / package / 'package.xml').getroot()
    run = {e.text.strip() for tag in ('exec_depend', 'depend') for e in root.iter(tag)}
    return run, {e.text.strip() for e in root.iter('test_depend')}


def setup_requires(package: str) -> tuple[list[str], dict[str, list[str]]]:
    """(install_requires, extras_require) as literally written in src/<package>/setup.py."""
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', None) == 'setup')
    kwargs = {k.arg: k.value for k in call.keywords}
    install = ast.literal_eval(kwargs['install_requires'])
    extras = ast.literal_eval(kwargs['extras_require']) if 'extras_require' in kwargs else {}
    return install, extras


def test_the_table_and_the_scan_see_every_package():
    on_disk = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())
    assert sorted(PACKAGES) == on_disk
    cs_imports = top_level_imports('tactile_cs')
    assert 'numpy' in cs_imports and 'os' not in cs_imports and 'tactile_cs' not in cs_imports


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared_in_package_xml_and_setup_py(package):
    imports = top_level_imports(package)
    run_keys, _ = package_xml_depends(package)
    install, _ = setup_requires(package)
    problems = []
    for name, where in sorted(imports.items()):
        if name in ROS_PACKAGES or name in PACKAGES:
            if name not in run_keys:
                problems.append(f'{where} imports {name}: add '
                                f'<exec_depend>{name}</exec_depend> to src/{package}/package.xml')
        elif name not in THIRD_PARTY:
            problems.append(f'{where} imports {name}, which THIRD_PARTY in this test does not '
                            'know: add its (rosdep key, pip name)')
        else:
            key, pip_name = THIRD_PARTY[name]
            if key not in run_keys:
                problems.append(f'{where} imports {name}: add '
                                f'<exec_depend>{key}</exec_depend> to src/{package}/package.xml')
            if pip_name not in install:
                problems.append(f'{where} imports {name}: add {pip_name!r} to install_requires '
                                f'in src/{package}/setup.py')
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize('package', PACKAGES)
def test_nothing_third_party_is_declared_that_is_not_imported(package):
    imported = set(top_level_imports(package))
    run_keys, _ = package_xml_depends(package)
    install, _ = setup_requires(package)
    by_key = {key: name for name, (key, _) in THIRD_PARTY.items()}
    by_pip = {pip_name: name for name, (_, pip_name) in THIRD_PARTY.items()}
    stale = [f'package.xml: {key}' for key in sorted(run_keys - ROS_PACKAGES - set(PACKAGES))
             if by_key.get(key) not in imported]
    stale += [f'setup.py: {pip_name}' for pip_name in install
              if pip_name not in BUILD_REQUIRES and by_pip.get(pip_name) not in imported]
    assert not stale, f'{package} declares what it never imports: {stale}'


@pytest.mark.parametrize('package', PACKAGES)
def test_install_requires_holds_unpinned_pip_names_only(package):
    install, extras = setup_requires(package)
    for req in install + [r for reqs in extras.values() for r in reqs]:
        assert not any(c in req for c in '<>=!~; '), f'{package} pins {req!r} (pins: requirements/)'
        assert req not in ROS_PACKAGES and not req.startswith('tactile'), \
            f'{package}: {req!r} is a ROS package (package.xml only)'
    assert set(extras) <= {'test', 'bench'} and 'pytest' in extras.get('test', [])


def test_every_rosdep_key_is_upstream_or_ours():
    upstream = {'python3-numpy', 'python3-scipy', 'python3-sklearn', 'python3-matplotlib',
                'python3-tqdm', 'python3-yaml', 'python3-serial', 'python3-aiohttp',
                'python3-trimesh-pip', 'python3-rosbags-pip', 'python3-pytest',
                'python3-hypothesis', 'python3-websockets', 'mcap-ros2-support'}
    keys = {key for key, _ in THIRD_PARTY.values()}
    for package in PACKAGES:
        run_keys, test_keys = package_xml_depends(package)
        keys |= (run_keys | test_keys) - ROS_PACKAGES - set(PACKAGES)
    unknown = keys - upstream - OUR_ROSDEP_KEYS
    assert not unknown, f'rosdep keys neither upstream nor in rosdep/tactile.yaml: {unknown}'
    assert not (upstream & OUR_ROSDEP_KEYS), 'rosdep/tactile.yaml redefines an upstream key'
