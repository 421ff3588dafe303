"""The paper's four (strategy, controller) combinations and their labels, in one table.

Tables 3-5 and Figures 6-9 compare theta_r, theta_TR and theta_TVR under FOSMC and
theta_r under the hybrid prescribed-time controller; every tool that runs or reports
"the paper's combinations" takes them, their keys and their labels from here.
"""
from __future__ import annotations

from diffbot_interception.core.spec import FOLLOWERS

#: (strategy, controller) of Tables 3-5, in the paper's order
PAPER_COMBOS = (('reference', 'fosmc'), ('line_of_sight', 'fosmc'),
                ('interception', 'fosmc'), ('reference', 'hptc'))


def combo_key(strategy: str, controller: str) -> str:
    """``'<strategy>+<controller>'``: the key of a combination in files and tables; a path
    follower (rpp, graceful, mppi: no strategy applies) is keyed by its name alone."""
    return controller if controller in FOLLOWERS else f'{strategy}+{controller}'


KEYS = tuple(combo_key(s, c) for s, c in PAPER_COMBOS)
REF, LOS, TVR, HPTC = KEYS
#: plain-text (Markdown) names in the paper's notation
NAMES = {REF: 'θ_r + FOSMC', LOS: 'θ_TR + FOSMC', TVR: 'θ_TVR + FOSMC', HPTC: 'θ_r + HPTC'}
#: matplotlib (mathtext) labels
STRATEGY_LABELS = {'reference': r'$\theta_{d1}=\theta_r$',
                   'line_of_sight': r'$\theta_{d2}=\theta_{TR}$',
                   'interception': r'$\theta_{d3}=\theta_{TVR}$'}
CONTROLLER_LABELS = {'fosmc': 'FOSMC', 'hptc': 'HPTC', 'kanayama': 'Kanayama'}
#: Nav2's path followers: no strategy applies to them, their label is theirs alone
FOLLOWER_LABELS = {'rpp': 'Regulated Pure Pursuit', 'graceful': 'Graceful', 'mppi': 'MPPI'}


def combo_label(strategy: str, controller: str) -> str:
    """Legend label of a combination, in the paper's notation (a path follower: its name)."""
    if controller in FOLLOWER_LABELS:
        return FOLLOWER_LABELS[controller]
    return f'{STRATEGY_LABELS[strategy]} + {CONTROLLER_LABELS[controller]}'
