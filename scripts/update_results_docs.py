"""Put one reproduce run (and its simulation ablations) into the docs, the README and the fixtures.

    .venv/bin/python scripts/update_results_docs.py RUN_DIR [--ablation SLUG=RUN_DIR ...]

RUN_DIR is the ``--out`` of ``tactile reproduce --mesh-dir ../shared/ycb --comparisons``; each
ablation is the ``--out`` of one of ``report.SIMULATION_ABLATIONS`` (slugs taxel2mm, solid_cans,
other_can_sizes, depth_scaled). Copies results.md and the figures into docs/, writes the trimmed
results.json fixtures that ``tests/classify/test_classify_docs_numbers.py`` checks the docs against,
and regenerates the results and ablation blocks of README.md and docs/classification.md. Prose that
quotes numbers outside the generated blocks is not touched: reread it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / 'tests' / 'classify' / 'fixtures'


def _load(run_dir: Path) -> dict:
    return json.loads((run_dir / 'results.json').read_text(encoding='utf-8'))


def _load_fixture(name: str) -> dict:
    return json.loads((FIXTURES / name).read_text(encoding='utf-8'))


def _write_fixture(results: dict, name: str) -> None:
    from tactile_experiments.report import trim_results
    (FIXTURES / name).write_text(json.dumps(trim_results(results), indent=1, sort_keys=True) + '\n',
                                 encoding='utf-8')


def main(argv=None) -> int:
    from tactile_experiments import report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('run_dir', type=Path)
    ap.add_argument('--ablation', action='append', default=[], metavar='SLUG=RUN_DIR')
    args = ap.parse_args(argv)
    names = {slug: name for name, slug in report.SIMULATION_ABLATIONS}
    base = _load(args.run_dir)
    if not base['settings'].get('comparisons'):
        print('warning: the run has no --comparisons; results.md will lack those tables',
              file=sys.stderr)
    shutil.copy(args.run_dir / 'results.md', ROOT / 'docs' / 'reproduction' / 'results.md')
    for png in ('signal_size', 'training_size', 'confusion'):
        shutil.copy(args.run_dir / f'{png}.png', ROOT / 'docs' / 'images' / f'{png}.png')
    _write_fixture(base, 'results_fixture.json')
    variants = {}
    for item in args.ablation:
        slug, _, run_dir = item.partition('=')
        if slug not in names:
            ap.error(f'unknown ablation {slug!r}; expected one of {sorted(names)}')
        res = _load(Path(run_dir))
        shutil.copy(Path(run_dir) / 'results.md',
                    ROOT / 'docs' / 'reproduction' / f'results_{slug}.md')
        _write_fixture(res, f'results_fixture_{slug}.json')
        variants[names[slug]] = res
    for name, slug in report.SIMULATION_ABLATIONS:
        # an ablation not rerun keeps its committed run (its block names that run's commit)
        if name not in variants and (FIXTURES / f'results_fixture_{slug}.json').exists():
            variants[name] = _load_fixture(f'results_fixture_{slug}.json')
    for doc in ('README.md', 'docs/classification.md'):
        path = ROOT / doc
        text = report.replace_block(path.read_text(encoding='utf-8'), report.summary_markdown(base),
                                    report.README_BEGIN, report.README_END)
        if doc.startswith('docs/') and variants:
            ordered = {name: variants[name]
                       for name, _ in report.SIMULATION_ABLATIONS if name in variants}
            text = report.replace_block(text, report.ablation_markdown(base, ordered),
                                        report.ABLATION_BEGIN, report.ABLATION_END)
        path.write_text(text, encoding='utf-8')
        print(f'updated {doc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
