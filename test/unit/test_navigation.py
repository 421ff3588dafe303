"""core.navigation: the path checks, Nav2's progress and goal checkers, a navigation's metrics."""
import math

import numpy as np

from diffbot_interception.core.navigation import (
    GoalChecker,
    NavigationStats,
    ProgressChecker,
    check_path,
    remaining_length,
)

LINE = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]


def test_check_path_accepts_a_path_in_the_tracking_frame():
    assert check_path(LINE, ['odom', 'odom', '', 'odom'], 'odom') == ''


def test_check_path_reasons():
    assert 'empty' in check_path([], ['odom'], 'odom')
    assert 'one pose' in check_path(LINE[:1], ['odom', 'odom'], 'odom')
    bad = [list(p) for p in LINE]
    bad[1][1] = math.nan
    assert 'pose 1 of 3 is not finite' in check_path(bad, ['odom'], 'odom')
    assert 'no frame_id' in check_path(LINE, [''], 'odom')


def test_a_path_in_map_names_both_remedies():
    why = check_path(LINE, ['map'], 'odom')
    assert "'map'" in why and 'global_frame: odom' in why and 'amcl_pose' in why
    # a pose of another frame inside a path in odom is refused too
    assert "'map'" in check_path(LINE, ['odom', 'odom', 'map', 'odom'], 'odom')


def test_remaining_length_from_the_nearest_vertex():
    assert math.isclose(remaining_length(LINE, 0.0, 0.0), 2.0)
    assert math.isclose(remaining_length(LINE, 1.0, 0.3), 0.3 + 1.0)
    assert math.isclose(remaining_length(LINE, 5.0, 0.0), 3.0)


def test_progress_checker_as_nav2_simple_progress_checker():
    pc = ProgressChecker(radius=0.5, allowance=10.0)
    assert pc.check(0.0, 0.0, 0.0)          # centres the circle
    assert pc.check(9.9, 0.4, 0.0)          # inside, in time
    assert not pc.check(10.1, 0.4, 0.0)     # inside, too long: no progress
    assert pc.check(10.2, 0.6, 0.0)         # out of the circle: a new one from here
    assert pc.check(20.1, 0.6, 0.0)
    assert not pc.check(20.3, 0.7, 0.0)
    pc.reset()
    assert pc.check(100.0, 0.7, 0.0)


def test_goal_checker_position_and_heading():
    gc = GoalChecker(xy=0.25, yaw=0.25)
    goal = (1.0, 1.0, math.pi - 0.1)
    assert gc.reached((1.2, 1.0, -math.pi + 0.1), goal)   # heading wraps
    assert not gc.reached((1.3, 1.0, goal[2]), goal)
    assert not gc.reached((1.0, 1.0, goal[2] - 0.3), goal)


def test_navigation_stats_merge_replans():
    nav = NavigationStats(10.0, poses=50)
    for d in (0.1, 0.3, math.nan, 0.2):
        nav.sample(d)
    nav.replan(poses=40)
    rec = nav.summary(14.5, 'succeeded', 3)
    assert rec == {'navigation': 3, 'result': 'succeeded', 'plans': 2, 'poses': 40,
                   'duration_s': 4.5, 'tracking_error_mean_m': 0.2,
                   'tracking_error_max_m': 0.3, 'samples': 3}
    assert NavigationStats(0.0, 2).summary(1.0, 'canceled', 1)['tracking_error_mean_m'] is None


def test_check_path_takes_numpy_arrays():
    assert check_path(np.zeros((0, 3)), ['odom'], 'odom') == 'the path is empty'


class _Nav:
    xy_goal_tolerance, yaw_goal_tolerance = 0.1, 0.25
    required_movement_radius, movement_time_allowance, max_tracking_error = 0.5, 10.0, 1.0


def test_goal_judge_verdicts():
    from diffbot_interception.core.navigation import GoalJudge
    judge = GoalJudge(LINE, 0.0, _Nav())
    assert judge.goal == (2.0, 0.0, 0.0)
    assert judge.step(1.0, None, None) == ('', '')
    assert judge.step(10.5, None, None)[0] == 'FAILED_TO_MAKE_PROGRESS'
    assert judge.step(0.0, (0.0, 0.0, 0.0), (0.1, 0.0)) == ('', '')
    assert judge.step(1.0, (0.6, 0.0, 0.0), (2.0, 0.0))[0] == 'NO_VALID_CONTROL'
    assert judge.step(1.5, (1.95, 0.05, 0.1), None)[0] == 'NONE'
    assert judge.step(1.5, (1.95, 0.05, 0.5), None)[0] == ''   # heading off: not there
    assert math.isclose(judge.distance_to_goal((1.0, 0.0, 0.0)), 1.0)
    stuck = GoalJudge(LINE, 0.0, _Nav())
    assert stuck.step(0.0, (0.0, 0.0, 0.0), None)[0] == ''
    assert stuck.step(10.01, (0.2, 0.0, 0.0), None)[0] == 'FAILED_TO_MAKE_PROGRESS'
