"""Every ``tactile <verb> --help`` speaks in ``tactile`` verbs: no module names as titles
(``fake_device:``), no ``python -m ...`` or ``<package> <verb>`` spellings of a command
(``tactile_sim generate``), and every command it shows is a real verb."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tactile_tools import plugins

pytestmark = pytest.mark.processes

TACTILE = str(Path(sys.executable).parent / 'tactile')
VERBS = sorted(plugins.verbs())


def stale_names(text: str) -> list[str]:
    """The stale command spellings in a help text."""
    verbs = '|'.join(map(re.escape, VERBS))
    found = re.findall(r'python3? -m \S+', text)
    found += re.findall(rf'\btactile_[a-z]+ (?:{verbs})\b', text)
    # a module as the title: '``fake_device``: ...' or 'run_graph: ...' (indented lines that
    # start so are examples of a tool's output, e.g. '    fake_device: /dev/pts/7')
    found += re.findall(r'^\s*``([a-z]+_[a-z_]+)``: ', text, re.M)
    found += re.findall(r'^([a-z]+_[a-z_]+): ', text, re.M)
    for line in text.splitlines():
        m = re.match(r'\s*(?:\$ )?tactile ([a-z][\w-]*)', line)
        if m and m.group(1) not in VERBS:
            found.append(f'tactile {m.group(1)}')
    return found


def test_the_stale_name_check_finds_what_it_should():
    assert stale_names('a dataset bag (``tactile_sim generate``)') == ['tactile_sim generate']
    assert stale_names('run it with python -m tactile_tools.run_graph') == [
        'python -m tactile_tools.run_graph']
    assert stale_names('``fake_device``: a simulated skin') == ['fake_device']
    assert stale_names('    tactile simulate --out x') == ['tactile simulate']
    assert stale_names('run_graph: start a graph') == ['run_graph']
    assert stale_names('    tactile generate --out x\nthe tactile skin') == []
    assert stale_names('    fake_device: /dev/pts/7') == []          # its output


def test_every_verbs_help_names_tactile_verbs():
    procs = {verb: subprocess.Popen([TACTILE, verb, '--help'], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for verb in VERBS}
    procs['(none)'] = subprocess.Popen([TACTILE, '--help'], stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
    stale = {}
    for verb, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, (verb, err)
        assert out.strip(), verb
        if stale_names(out):
            stale[verb] = stale_names(out)
    assert stale == {}, stale
