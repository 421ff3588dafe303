"""The study statistics (studies/stats.py, studies/summary.judge_claims) against known answers.

Wilson intervals against the closed form and published values, the bootstrap CI against
the normal-theory interval of a large sample and against degenerate samples, paired
fractions on hand-counted samples, and the claims' verdicts on rows built so that each
claim holds, fails or stays undecided by construction.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from diffbot_interception.core.combos import HPTC, LOS, REF, TVR
from diffbot_interception.studies.stats import bootstrap_ci, describe, paired, verdict, wilson
from diffbot_interception.studies.summary import judge_claims

Z = 1.959963984540054


@pytest.mark.parametrize('k, n, lo, hi', [
    (5, 10, 0.2366, 0.7634),    # textbook values (Newcombe 1998, Wilson without correction)
    (0, 10, 0.0, 0.2775),       # k = 0: the upper end is z^2 / (n + z^2)
    (10, 10, 0.7225, 1.0),
    (81, 263, 0.2553, 0.3662),  # Wikipedia's "binomial proportion confidence interval" example
])
def test_wilson_interval_matches_published_values(k, n, lo, hi):
    got = wilson(k, n)
    assert got == pytest.approx([lo, hi], abs=5e-4)


def test_wilson_interval_edges_and_symmetry():
    assert wilson(0, 10)[1] == pytest.approx(Z * Z / (10 + Z * Z))
    a, b = wilson(3, 20), wilson(17, 20)
    assert a[0] == pytest.approx(1 - b[1]) and a[1] == pytest.approx(1 - b[0])
    assert all(math.isnan(v) for v in wilson(0, 0))
    lo, hi = wilson(2.5, 5)
    assert lo < 0.5 < hi and hi - lo > wilson(5, 10)[1] - wilson(5, 10)[0]  # fewer: wider


def test_bootstrap_ci_of_a_large_sample_matches_the_normal_interval():
    rng = np.random.default_rng(1)
    values = rng.normal(3.0, 2.0, 2000)
    lo, hi = bootstrap_ci(values, np.random.default_rng(2))
    se = values.std(ddof=0) / math.sqrt(values.size)
    assert lo == pytest.approx(values.mean() - Z * se, abs=0.25 * se)
    assert hi == pytest.approx(values.mean() + Z * se, abs=0.25 * se)


def test_bootstrap_ci_in_several_blocks_equals_the_normal_interval_too():
    """n = 5000: 400 resamples per block, three blocks (the memory bound's loop)."""
    values = (np.arange(5000) % 2).astype(float)  # half ones: mean 0.5, sd 0.5
    lo, hi = bootstrap_ci(values, np.random.default_rng(3))
    se = 0.5 / math.sqrt(5000)
    assert lo == pytest.approx(0.5 - Z * se, abs=0.3 * se)
    assert hi == pytest.approx(0.5 + Z * se, abs=0.3 * se)


def test_bootstrap_ci_degenerate_samples_and_seeding():
    assert bootstrap_ci(np.full(7, 2.5), np.random.default_rng(0)) == [2.5, 2.5]
    assert bootstrap_ci(np.array([4.0]), np.random.default_rng(0)) == [4.0, 4.0]
    assert all(math.isnan(v) for v in bootstrap_ci(np.array([]), np.random.default_rng(0)))
    v = np.array([1.0, 2.0, 3.0, 10.0])
    assert bootstrap_ci(v, np.random.default_rng(5)) == bootstrap_ci(v, np.random.default_rng(5))
    lo, hi = bootstrap_ci(v, np.random.default_rng(5))
    assert 1.0 <= lo < v.mean() < hi <= 10.0


def test_describe_known_sample():
    d = describe([1.0, 2.0, 3.0, 4.0, math.nan, math.inf], np.random.default_rng(0))
    assert d['n'] == 4 and d['mean'] == 2.5 and d['q50'] == 2.5
    assert d['std'] == pytest.approx(math.sqrt(5 / 3))  # sample std (ddof 1)
    assert d['q05'] == pytest.approx(1.15) and d['q95'] == pytest.approx(3.85)
    assert describe([math.nan], np.random.default_rng(0))['n'] == 0


def rows(values, diverged=()):
    return {s: {'diverged': s in diverged, 'J': v} for s, v in enumerate(values)}


def test_paired_counts_wins_ties_halves_and_divergence_as_a_loss():
    a = rows([1.0, 2.0, 3.0, 4.0, math.nan, 5.0], diverged={5})
    b = rows([2.0, 2.0, 1.0, 5.0, 1.0, 9.0, 0.0])  # sample 6 has no partner: not counted
    res = paired(a, b, 'J')
    # a lower: 0 and 3 (1 + 1), tie at 1 (0.5); a higher at 2; NaN (4) and diverged (5) lose
    assert res['n'] == 6 and res['fraction'] == pytest.approx(2.5 / 6)
    assert res['ci95'] == pytest.approx(wilson(2.5, 6))
    higher = paired(a, b, 'J', higher=True)
    # "higher" wins are sample 2, and the NaN/diverged runs (+inf) beat the finite ones
    assert higher['fraction'] == pytest.approx((1 + 0.5 + 2) / 6)
    both = paired(rows([math.nan]), rows([math.nan]), 'J')
    assert both['fraction'] == 0.5  # two missing values tie
    none = paired({}, b, 'J')
    assert none['n'] == 0 and none['fraction'] is None and verdict(none['ci95']) == 'undecided'


def test_verdict_reads_the_whole_interval():
    assert verdict(wilson(20, 20)) == 'holds'
    assert verdict(wilson(0, 20)) == 'fails'
    assert verdict(wilson(10, 20)) == 'undecided'
    assert verdict(wilson(13, 20)) == 'undecided'  # 0.65, but the CI reaches below 1/2
    assert verdict(wilson(0, 0)) == 'undecided' and verdict([None, None]) == 'undecided'


def _sample_rows(n):
    """At grid point 0: TVR beats REF on J_itse_own in every sample, loses to LOS in every
    sample, and wins half against HPTC on T_c (alternating); grid point 1: TVR diverges."""
    out = []
    for g in (0, 1):
        for s in range(n):
            base = {'grid_point': g, 'sample': s, 'J_itse_pose': 1.0, 'w_total_variation': 1.0,
                    'energy_total': 1.0, 'peak_during_x_e': 0.1, 'peak_during_y_e': 0.1}
            own = {TVR: 1.0, REF: 2.0, LOS: 0.5, HPTC: 1.0}
            tc = {TVR: 1.0 + (s % 2) * 2.0, REF: 5.0, LOS: 5.0, HPTC: 2.0}
            for combo in (TVR, REF, LOS, HPTC):
                out.append({**base, 'combo': combo, 'J_itse_own': own[combo], 'T_c': tc[combo],
                            'diverged': g == 1 and combo == TVR})
    return out


def test_judge_claims_gives_the_verdicts_the_rows_were_built_for():
    combos = [SimpleNamespace(key=k) for k in (REF, LOS, TVR, HPTC)]
    spec = SimpleNamespace(combos=combos, grid_points=[{'p': 0}, {'p': 1}])
    claims = judge_claims(spec, _sample_rows(40))
    got = {(c['claim'], c['grid_point'], c['against']): c for c in claims}
    assert got[('lowest_J_own', 0, REF)]['verdict'] == 'holds'
    assert got[('lowest_J_own', 0, REF)]['fraction_holds'] == 1.0
    assert got[('lowest_J_own', 0, LOS)]['verdict'] == 'fails'
    assert got[('fastest', 0, HPTC)]['fraction_holds'] == 0.5
    assert got[('fastest', 0, HPTC)]['verdict'] == 'undecided'
    assert got[('fastest', 0, REF)]['verdict'] == 'holds'
    assert got[('smoothest', 0, REF)]['fraction_holds'] == 0.5  # equal values: all ties
    # grid point 1: the claimed combo diverged everywhere, so it loses every comparison ...
    assert all(c['verdict'] == 'fails' for c in claims
               if c['grid_point'] == 1 and c['claim'] != 'deviates_more')
    # ... except where higher is the claim (a diverged run counts as +inf: it "deviates more")
    assert all(c['verdict'] == 'holds' for c in claims
               if c['grid_point'] == 1 and c['claim'] == 'deviates_more')
    assert all(c['n'] == 40 for c in claims)
    # a claim whose combo is not in the study is not judged
    spec2 = SimpleNamespace(combos=[SimpleNamespace(key=REF), SimpleNamespace(key=LOS)],
                            grid_points=[{'p': 0}])
    assert judge_claims(spec2, _sample_rows(4)) == []
