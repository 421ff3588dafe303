"""``diffbot reproduce --quick`` end to end (a real subprocess), and the claim checks on
synthetic numbers: every verdict is computed from the data, the paper's values only
appear labelled as the paper's."""
import copy
import json
import math
import re
from pathlib import Path

import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.graph import run_diffbot
from diffbot_interception.tools import paper_values, tuning
from diffbot_interception.tools import reproduction as rc

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'paper_circle.yaml'
CLAIM_IDS = ('lowest_J', 'lowest_J_pose', 'fastest', 'smoothest', 'deviates_more', 'los_worst')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def diffbot(*args, cwd=ROOT):
    return run_diffbot(*args, cwd=cwd, timeout=150)


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp('repro') / 'out'
    proc = diffbot('reproduce', '--quick', '--seed', 3, '--out', out)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / 'reproduction.json').read_text())
    return out, proc, doc, (out / 'REPRODUCTION.md').read_text()


def test_files_and_figures(quick):
    out, proc, doc, md = quick
    for name in ('REPRODUCTION.md', 'reproduction.json', 'metrics.json'):
        assert (out / name).is_file()
    for rel in doc['figures']['tuned'] + doc['figures']['paper_gains']:
        assert (out / rel).read_bytes().startswith(PNG_MAGIC)
        assert f']({rel})' in md  # embedded in the markdown
    assert len(doc['figures']['tuned']) >= 4
    assert 'seed 3 stage 1 reference+fosmc' in proc.stderr and 'best J' in proc.stderr
    assert 'stage 2 reference+hptc' in proc.stderr


def test_tables_beside_paper_values(quick):
    _, _, doc, md = quick
    for title in ('Table 3', 'Table 4', 'Table 5'):
        assert f'### {title}' in md
    assert '| g1 (paper) | g2 (paper) | J (paper) |' in md
    assert '| T_c (paper) |' in md
    assert re.search(r'\| paper \| 0\.01 \| 0\.01 \| 0\.001 \| 43\.514 \| 92\.6234 \| 0\.079 \|', md)
    assert '0.0588 |' in md  # Table 3's theta_TVR J in the paper column
    ev = doc['per_seed'][0]['evaluation']
    assert set(ev) == set(rc.KEYS)
    for key in rc.KEYS:
        for src in ('tuned', 'paper_gains'):
            rec = ev[key][src]
            assert rec['J_own'] is not None and rec['J_own'] > 0
            assert {'v', 'w'} == set(rec['transient_tv'])
    assert ev[rc.TVR]['paper_gains']['values'] == pytest.approx({'g1': 13.1741, 'g2': 32.7398})
    assert doc['paper']['label'].startswith("the paper's published values")
    assert doc['setup']['quick'] is True and '--quick run' in md


def test_our_numbers_are_computed(quick):
    """The tuned values in the report give its J in a fresh simulation."""
    _, _, doc, md = quick
    rec = doc['per_seed'][0]['evaluation'][rc.HPTC]['tuned']
    cfg = tuning.apply_values(tuning.combo_config(load_config(CONFIG), 'reference', 'hptc',
                                                  perturb=False),
                              list(rec['values']), list(rec['values'].values()))
    assert simulate(cfg, record=False).J_own[0] == pytest.approx(rec['J_own'], rel=1e-12)
    assert rec['J_own'] != paper_values.TABLE4['J']
    assert rc.fmt_value(rec['J_own']) in md


def test_claims_marked_with_numbers(quick):
    _, proc, doc, md = quick
    claims = doc['per_seed'][0]['claims']['tuned']
    assert tuple(c['id'] for c in claims) == CLAIM_IDS
    for c in claims:
        assert isinstance(c['holds'], bool)
        verdict = '**holds**' if c['holds'] else '**does not hold**'
        assert f'| {c["claim"]} | {verdict} |' in md
        assert c['numbers'].replace('|', '\\|') in md
        assert re.search(r'\d', c['numbers'])
        assert ('HOLDS' if c['holds'] else 'DOES NOT HOLD') in proc.stdout
    assert "## What differs from the paper's setup, and why" in md
    for topic in ('Reference heading', 'Desired orientations', 'Singularity floor',
                  'HPTC guards', 'Dynamic controller gains', 'Integration', 'PSO', 'T_c definition'):
        assert f'**{topic}' in md


def test_metrics_json(quick):
    out, _, _, _ = quick
    doc = json.loads((out / 'metrics.json').read_text())
    assert doc['tool'] == 'reproduce' and doc['source'] == 'reproduce'
    runs = doc['runs']
    assert len(runs) == 8
    assert all(r['source'] == 'reproduce' and r['perturbed'] is True for r in runs)
    assert {(r['strategy'], r['controller'], r['gains_source']) for r in runs} == {
        (s, c, g) for s, c in rc.COMBOS for g in ('tuned', 'paper_gains')}


def _records(over=None):
    """Synthetic records where theta_TVR is best in everything but the perturbation."""
    base = {'J_own': 0.1, 'J_pose': 0.1, 'T_c': 1.0, 'transient_tv': {'v': 10.0, 'w': 10.0},
            'peak_during': 0.05}
    rec = {k: copy.deepcopy(base) for k in rc.KEYS}
    rec[rc.TVR].update(J_own=0.05, J_pose=0.06, T_c=0.5, transient_tv={'v': 1.0, 'w': 2.0},
                       peak_during=0.2)
    rec[rc.LOS].update(J_own=0.4, T_c=3.0)
    for (key, field), value in (over or {}).items():
        rec[key][field] = value
    return rec


def test_claims_follow_the_data():
    verdicts = {c['id']: c['holds'] for c in rc.claims(_records())}
    assert all(verdicts.values())
    flipped = {c['id']: c['holds'] for c in rc.claims(_records({
        (rc.HPTC, 'J_own'): 0.01, (rc.HPTC, 'J_pose'): 0.01, (rc.REF, 'T_c'): 0.1,
        (rc.REF, 'transient_tv'): {'v': 0.5, 'w': 50.0}, (rc.HPTC, 'peak_during'): 0.3,
        (rc.LOS, 'T_c'): math.nan}))}
    assert flipped == {'lowest_J': False, 'lowest_J_pose': False, 'fastest': False,
                       'smoothest': False, 'deviates_more': False, 'los_worst': True}
    never = rc.claims(_records({(rc.TVR, 'T_c'): None}))
    assert next(c for c in never if c['id'] == 'fastest')['holds'] is False


def test_seeds_spread_and_bad_seeds(tmp_path):
    proc = diffbot('reproduce', '--quick', '--seeds', 2, '--no-figures', '--out', tmp_path)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / 'reproduction.json').read_text())
    assert [s['seed'] for s in doc['per_seed']] == [0, 1]
    # the spread is that of the per-seed tuned values (sample std of two: |a - b| / sqrt 2)
    for name in ('g1', 'J_own'):
        rec = [s['evaluation'][rc.TVR]['tuned'] for s in doc['per_seed']]
        a, b = (r['values'][name] if name in r['values'] else r[name] for r in rec)
        stats = doc['spread'][rc.TVR][name]
        assert stats['n'] == 2 and stats['never'] == 0, stats
        assert stats['mean'] == pytest.approx((a + b) / 2, rel=1e-12), (name, stats, a, b)
        assert stats['std'] == pytest.approx(abs(a - b) / math.sqrt(2), rel=1e-12, abs=1e-15)
        assert (stats['min'], stats['max']) == (min(a, b), max(a, b))
    md = (tmp_path / 'REPRODUCTION.md').read_text()
    assert '## Spread over 2 tuning seeds' in md and 'of 2 seeds' in md
    assert not (tmp_path / 'figures').exists()
    bad = diffbot('reproduce', '--seeds', 0, '--out', tmp_path / 'x')
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and '--seeds' in bad.stderr


def test_realistic_limits_apply_to_tuning_and_evaluation(tmp_path):
    from diffbot_interception.tools.limits import LIMIT_SETS
    proc = diffbot('reproduce', '--quick', '--limits', 'realistic', '--no-figures', '--out', tmp_path)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / 'reproduction.json').read_text())
    assert doc['setup']['limits'] == {'set': 'realistic', 'values': LIMIT_SETS['realistic']}
    assert '**Limits "realistic".**' in (tmp_path / 'REPRODUCTION.md').read_text()
    runs = json.loads((tmp_path / 'metrics.json').read_text())['runs']
    for run in runs:  # every evaluated command respects the limits
        assert run['control_effort']['v_peak'] <= LIMIT_SETS['realistic']['limits.v_max'] + 1e-9
        assert run['control_effort']['w_peak'] <= LIMIT_SETS['realistic']['limits.w_max'] + 1e-9
