"""Which processes bringup starts for each layout (--composed, --chain, --processes, defaults)."""
import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.launch import bringup


def _procs(tmp_path, *argv):
    args = bringup.default_layout(bringup.build_parser().parse_args(list(argv)))
    cfg = load_config(None, {'ros.mode': 'realtime'})
    topics = {t: '/' + t for t in bringup.GRAPH_TOPICS}
    return bringup.node_processes(cfg, args, tmp_path, tmp_path / 'params.yaml', [], topics)


@pytest.mark.parametrize('argv, expected', [
    ((), [('composed', ['recorder', 'reference', 'error_transform', 'controller', 'plant'])]),
    (('--no-plant',), [('recorder', None), ('reference', None), ('error_transform', None),
                       ('controller', None)]),
    (('--no-plant', '--chain'), [('recorder', None),
                                 ('composed', ['reference', 'error_transform', 'controller'])]),
    (('--no-plant', '--chain', '--no-record'), [('composed', ['reference', 'error_transform',
                                                             'controller'])]),
    (('--chain',), [('recorder', None),
                    ('composed', ['reference', 'error_transform', 'controller', 'plant'])]),
    (('--no-plant', '--processes'), [('recorder', None), ('reference', None),
                                     ('error_transform', None), ('controller', None)]),
    (('--no-plant', '--composed'), [('composed', ['recorder', 'reference', 'error_transform',
                                                  'controller'])]),
])
def test_each_layout_starts_its_processes(tmp_path, argv, expected):
    procs = _procs(tmp_path, *argv)
    assert [(p.name, getattr(p, 'members', None)) for p in procs] == expected
    composed = [p for p in procs if p.name == 'composed']
    # the recorder records once: in the composed process, or in its own, never both
    assert sum(p.name == 'recorder' for p in procs) + sum('--record' in p.args for p in composed) \
        == (0 if '--no-record' in argv else 1)


def test_chain_and_processes_and_composed_are_exclusive():
    with pytest.raises(SystemExit):
        bringup.build_parser().parse_args(['--chain', '--processes'])
