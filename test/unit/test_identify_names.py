"""Issue 22 item 1: a driver under names of its own (/husky/cmd_vel, /husky/odom).

Here: picking topics by type from a bag's topic list (identification.driver_topics) and the
remaps' round trip through a header.  The graph part (the README's steps as bringup and
identify print them, under /husky names, the names reaching every step) is the skid-steer
case of test/graph/test_identify_bases_graph.py.
"""
from types import SimpleNamespace

import pytest

from diffbot_interception.identification.driver_topics import (
    TopicChoiceError,
    find_topics,
    read_remaps,
    remap_comment,
    remap_flags,
)

TWIST, STAMPED = 'geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped'
ODOM = 'nav_msgs/msg/Odometry'


def info(**topics):
    """A bag's {topic: TopicInfo-like} of name=(type, count) (names with '__' for '/')."""
    return {name.replace('__', '/'): SimpleNamespace(type=t, message_count=n)
            for name, (t, n) in topics.items()}


def test_one_topic_of_each_type_is_taken_whatever_its_name():
    bag = info(__husky__cmd_vel=(STAMPED, 10), __husky__odom=(ODOM, 20), __tf=('tf2_msgs/msg/TFMessage', 5))
    assert find_topics(bag) == ('/husky/cmd_vel', '/husky/odom')


def test_of_several_the_ones_named_cmd_vel_and_odom():
    """Our own bags hold /reference (Odometry) and /perturbation (Twist) beside them."""
    bag = info(__cmd_vel=(STAMPED, 10), __perturbation=(TWIST, 10), __odom=(ODOM, 20),
               __reference=(ODOM, 20), __empty__odom2=(ODOM, 0))
    assert find_topics(bag) == ('/cmd_vel', '/odom')
    assert find_topics(bag, '/perturbation') == ('/perturbation', '/odom')


def test_ambiguous_or_missing_topics_ask_for_the_flag_listing_candidates():
    bag = info(__a__cmd_vel=(STAMPED, 10), __b__cmd_vel=(STAMPED, 12), __odom=(ODOM, 20))
    with pytest.raises(TopicChoiceError) as exc:
        find_topics(bag)
    text = str(exc.value)
    assert '/a/cmd_vel [geometry_msgs/msg/TwistStamped, 10 messages]' in text
    assert '/b/cmd_vel' in text and '--cmd-topic NAME' in text
    with pytest.raises(TopicChoiceError, match='no odometry topic .* topics: /a/cmd_vel'):
        find_topics(info(__a__cmd_vel=(STAMPED, 10)))


def test_remap_flags_round_trip_through_a_header(tmp_path):
    assert remap_flags('/cmd_vel', '/odom') == ''
    flags = remap_flags('/husky/cmd_vel', '/odom')
    assert flags == ' --remap cmd_vel:=/husky/cmd_vel'
    path = tmp_path / 'p.yaml'
    path.write_text(f'# first\n# {remap_comment("/husky/cmd_vel", "/husky/odom")}\n/**:\n')
    assert read_remaps(path) == ' --remap cmd_vel:=/husky/cmd_vel --remap odom:=/husky/odom'
    path.write_text(f'# {remap_comment("/cmd_vel", "/odom")}\n/**:\n')
    assert read_remaps(path) == '' and read_remaps(None) == ''

