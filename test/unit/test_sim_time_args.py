"""bringup's use_sim_time (issue 21 item 6): --sim-time or --set use_sim_time=true, realtime
only; every node process then gets use_sim_time:=true and the scenario's t is /clock's."""
import pytest

from diffbot_interception.core.params import ConfigError
from diffbot_interception.launch.bringup import ConfigSource, build_parser, node_processes, resolve_config


def _resolve(*argv):
    args = build_parser().parse_args(list(argv))
    return args, resolve_config(args, ConfigSource.read(args))


@pytest.mark.parametrize('argv', [('--no-plant', '--sim-time'),
                                  ('--no-plant', '--set', 'use_sim_time=true'),
                                  ('--mode', 'realtime', '--sim-time')])
def test_sim_time_in_realtime_gives_every_node_use_sim_time(argv, tmp_path):
    args, cfg = _resolve(*argv, '--processes')
    assert args.sim_time and cfg.ros.mode == 'realtime'
    assert cfg.ros.start_time == 0.0   # t = the simulator's /clock, not an epoch time
    procs = node_processes(cfg, args, tmp_path, tmp_path / 'params.yaml', [], {})
    assert procs and all(p.use_sim_time for p in procs), [(p.name, p.use_sim_time) for p in procs]


def test_without_sim_time_realtime_runs_on_the_wall_clock(tmp_path):
    args, cfg = _resolve('--no-plant', '--processes', '--set', 'use_sim_time=false')
    assert not args.sim_time and cfg.ros.start_time > 0.0
    procs = node_processes(cfg, args, tmp_path, tmp_path / 'params.yaml', [], {})
    assert not any(p.use_sim_time for p in procs)


@pytest.mark.parametrize('argv, message', [
    (('--sim-time',), 'lockstep runs on the'),
    (('--no-plant', '--set', 'use_sim_time=maybe'), "use_sim_time = 'maybe' refused"),
])
def test_sim_time_refused_with_a_reason(argv, message):
    with pytest.raises(ConfigError, match=message):
        _resolve(*argv)
