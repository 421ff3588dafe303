"""core.odom_watch: the two rules of a driver restart (silence, a jump), free of ROS."""
import math

from diffbot_interception.core.odom_watch import OdomWatch


def driven(watch, t0=0.0, t1=2.0, v=0.5, rate=50.0):
    """Odometry of a robot going straight along x at ``v`` [m/s] from t0 to t1 [s]."""
    n = int(round((t1 - t0) * rate))
    for k in range(n + 1):
        t = t0 + k / rate
        watch.offer(t, v * t, 0.0, v)


def test_continuous_motion_is_no_reason():
    watch = OdomWatch(timeout=1.0, jump=0.5)
    driven(watch, v=3.0)   # fast, but what its own speed explains
    assert watch.reason(2.0) == ''


def test_silence_beyond_the_timeout_names_it():
    watch = OdomWatch(timeout=1.0, jump=0.5)
    assert watch.reason(100.0) == ''   # nothing heard yet: not judged
    driven(watch)
    assert watch.reason(2.9) == ''
    why = watch.reason(3.1)
    assert 'no odometry for 1.1 s' in why and 'navigation.odom_timeout' in why


def test_a_reset_to_the_origin_is_a_jump_until_cleared():
    watch = OdomWatch(timeout=1.0, jump=0.5)
    driven(watch)   # at x = 1.0 m
    watch.offer(2.02, 0.0, 0.0, 0.0)
    why = watch.reason(2.02)
    assert why.startswith('odometry jumped 1.00 m') and 'navigation.odom_jump' in why
    watch.clear()
    assert watch.reason(2.03) == ''


def test_a_return_after_an_outage_allows_the_motion_its_speed_explains():
    watch = OdomWatch(timeout=10.0, jump=0.2)
    watch.offer(0.0, 0.0, 0.0, 1.0)
    watch.offer(0.5, 0.6, 0.0, 1.0)   # 0.6 m in 0.5 s at 1 m/s: within 0.2 + 0.5
    assert watch.reason(0.5) == ''
    watch.offer(0.52, 0.6, 0.9, 0.0)   # 0.9 m sideways in 20 ms
    assert 'jumped' in watch.reason(0.52)


def test_non_finite_odometry_is_ignored():
    watch = OdomWatch(timeout=1.0, jump=0.5)
    watch.offer(0.0, 1.0, 1.0, 0.0)
    watch.offer(0.02, math.nan, 0.0, 0.0)
    watch.offer(0.04, 1.0, 1.0, math.inf)
    assert watch.reason(0.05) == ''


def judged(watch, t0, t1, rate=10.0):
    """The follow_path node's feedback timer: tick() and reason() at ``rate`` [Hz] from t0 to
    t1 [s]."""
    out = []
    for k in range(int(round((t1 - t0) * rate)) + 1):
        watch.tick(t0 + k / rate)
        out.append(watch.reason(t0 + k / rate))
    return out


def test_a_stall_of_the_judging_process_is_not_the_drivers_silence():
    """rclpy's ActionServer converting a 100,000-pose goal held follow_path's executor 4 s
    (bench_replan): no odometry callback and no judgement ran, while the driver published.
    The first judgement after it counts the silence from then; the queued odometry is taken
    next; the goal goes on."""
    watch = OdomWatch(timeout=1.0, jump=0.5)
    driven(watch, 0.0, 2.0)
    assert set(judged(watch, 0.1, 2.0)) == {''}
    watch.clear()                        # the goal that came with the stall starts
    assert judged(watch, 6.0, 6.0) == ['']   # the first tick after the 4 s stall
    driven(watch, 6.0, 8.0)             # the queue (what the driver sent meanwhile), then on
    assert set(judged(watch, 6.1, 8.0)) == {''}


def test_a_driver_that_stopped_during_a_stall_is_found_one_timeout_later():
    watch = OdomWatch(timeout=1.0, jump=0.5)
    driven(watch, 0.0, 2.0)
    judged(watch, 0.1, 2.0)
    assert judged(watch, 6.0, 6.0) == ['']   # the stall: not judged as silence
    assert set(judged(watch, 6.1, 7.0)) == {''}
    why = watch.reason(7.1)
    assert 'no odometry for 1.1 s' in why
