"""Study specs with Nav2's path followers and waypoint files on a grid (issue 24 item 2)."""
from pathlib import Path

import pytest
import yaml

from diffbot_interception.core.errors import UsageError
from diffbot_interception.studies.design import load_spec

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def _spec(tmp_path, combos, vary=None):
    (tmp_path / 'paths').mkdir()
    for name in ('a', 'b'):
        (tmp_path / 'paths' / f'{name}.csv').write_text('x,y\n0,0\n1,0\n2,0.5\n')
    doc = {'base': str(CONFIG / 'benchmark_robot.yaml'), 'combos': combos, 'samples': 2,
           'vary': vary or {'path.file': {'grid': ['paths/a.csv', 'paths/b.csv']}}}
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_follower_has_no_strategy_and_is_keyed_by_its_name(tmp_path):
    spec = load_spec(_spec(tmp_path, [{'strategy': 'interception', 'controller': 'fosmc'},
                                      {'controller': 'rpp'}]))
    assert [c.key for c in spec.combos] == ['interception+fosmc', 'rpp']
    assert spec.combos[1].config.controller.name == 'rpp'


def test_a_strategy_on_a_follower_or_none_on_a_tracking_law_is_refused(tmp_path):
    with pytest.raises(UsageError, match=r"combos\[0\]\.strategy.*path follower"):
        load_spec(_spec(tmp_path, [{'strategy': 'reference', 'controller': 'mppi'}]))
    with pytest.raises(UsageError, match=r"combos\[0\]\.strategy.*None"):
        (tmp_path / 'other').mkdir()
        load_spec(_spec(tmp_path / 'other', [{'controller': 'kanayama'}]))


def test_waypoint_files_on_the_grid_are_found_from_the_spec_folder(tmp_path):
    spec = load_spec(_spec(tmp_path, [{'controller': 'graceful'}]))
    files = [p['path.file'] for p in spec.grid_points]
    assert files == [str((tmp_path / 'paths' / n).resolve()) for n in ('a.csv', 'b.csv')]
