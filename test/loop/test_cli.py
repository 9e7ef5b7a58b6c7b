"""The bring-up tools' flags: a value outside its range, or arguments rcl cannot parse, end
the tool with status 2 and a line that names the flag, before anything runs (they gave
tracebacks, a run that could not end, or a verdict on a typo)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from vsc_bringup import evaluate, replay, run, soak


@pytest.mark.parametrize('tool, argv, says', [
    (run.main, ['--domain-id', '300'], 'ROS domain id 300 outside 0-232'),
    (run.main, ['--domain-id', '-3'], 'ROS domain id -3 outside 0-232'),
    (evaluate.main, ['--paper-duration', '0'], '0 must be > 0'),
    (evaluate.main, ['--amplitude-stride', '0'], '0 must be >= 1'),
    (evaluate.main, ['--workers', '0'], '0 must be >= 1'),
    (evaluate.main, ['--paper-duration', 'nan'], "'nan' is not finite"),
    (soak.main, ['--loss-rate', '-1'], '-1 is not a probability'),
    (soak.main, ['--rate', '2'], '2 is not a probability'),
    (replay.main, ['bags/paper_step_none', '--regression', '--step-timeout', '-1'],
     '-1 must be > 0'),
    (replay.main, ['bags/paper_step_none', '--regression', '--json', '/nonexistent/x.json'],
     'folder /nonexistent does not exist'),
])
def test_a_flag_out_of_its_range_is_a_usage_error(tool, argv, says, capsys):
    try:
        status = tool(argv)                     # vsc_replay returns argparse's status
    except SystemExit as ended:
        status = ended.code
    assert status == 2
    assert says in capsys.readouterr().err


def test_evaluate_refuses_a_domain_id_without_room_for_its_workers(monkeypatch, capsys,
                                                                     tmp_path):
    monkeypatch.setenv('ROS_DOMAIN_ID', '231')
    assert evaluate.main(['--workers', '3', '--out', str(tmp_path / 'never')]) == 2
    assert 'ids 231-233 outside 0-232' in capsys.readouterr().err
    assert not (tmp_path / 'never').exists()        # refused before anything is made


def test_the_soak_refuses_a_used_bag_folder_before_building_anything(tmp_path, capsys):
    used = tmp_path / 'used'
    used.mkdir()
    (used / 'x').write_text('earlier')
    assert soak.main(['--duration', '1', '--bag', str(used)]) == 2
    err = capsys.readouterr().err
    assert 'not empty' in err and '[plant]' not in err


def test_mu_is_refused_by_its_flag_not_by_the_parameter_it_sets(tmp_path, capsys):
    """0.9 x 0.05 = 0.045 is below controller.mu's 0.05: the message named controller.mu,
    which the user never set."""
    assert run.main(['--mu', '0.05', '--bag', str(tmp_path / 'b')]) == 2
    err = capsys.readouterr().err
    assert '--mu 0.05: must be in [0.05556, 1.5]' in err and 'parameter' not in err.split(':')[1]
    assert not (tmp_path / 'b').exists()
    # the plant's own mu stops at 1.5 (the range said 2, and 1.8 was refused as 'mu')
    assert run.main(['--mu', '1.8', '--bag', str(tmp_path / 'b')]) == 2
    assert '--mu 1.8: must be in' in capsys.readouterr().err


@pytest.mark.ros
@pytest.mark.parametrize('ros_args, says', [
    (['-p', 'mode'], "Couldn't parse parameter override rule"),
    (['--params-file', '/nonexistent.yaml'], 'Error opening YAML file'),
])
def test_arguments_rcl_refuses_end_vsc_run_with_status_2(tmp_path, domain_id, capsys,
                                                         ros_args, says):
    assert run.main(['--duration', '0.1', '--bag', str(tmp_path / 'b'), '--progress', '0',
                     '--domain-id', str(domain_id), '--ros-args', *ros_args]) == 2
    err = capsys.readouterr().err
    assert says in err and 'Traceback' not in err


@pytest.mark.ros
def test_a_scenario_file_that_is_not_yaml_ends_vsc_run_with_status_2(tmp_path, domain_id,
                                                                     capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant:\n  ros__parameters:\n    mu: [1\n')
    assert run.main(['--scenario', str(bad), '--bag', str(tmp_path / 'b'), '--progress', '0',
                     '--domain-id', str(domain_id)]) == 2
    assert "Couldn't parse params file" in capsys.readouterr().err


@pytest.mark.ros
@pytest.mark.parametrize('ros_args', [['-p', 'mode:='], ['--params-file', '/nonexistent.yaml']])
def test_arguments_rcl_refuses_end_a_node_program_with_status_2(ros_env, ros_args):
    from vsc_bringup.run import _executable
    proc = subprocess.run(_executable('plant') + ['--ros-args', *ros_args], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert '[PlantNode] the arguments were refused' in proc.stderr
    assert 'Traceback' not in proc.stderr


@pytest.mark.ros
def test_a_duration_between_two_steps_completes(tmp_path, domain_id):
    """The plant ends at the step within half a step of ``duration`` (0.010 s for 0.0104 s);
    vsc_run wanted the full 0.0104 s and said STOPPED EARLY, status 1."""
    result = run.run_scenario(['--duration', '0.0104', '--bag', str(tmp_path / 'b'),
                               '--progress', '0', '--domain-id', str(domain_id)])
    assert result.completed and result.ok, result.summary()
    assert result.sim_time == pytest.approx(0.010)


@pytest.mark.ros
def test_a_run_until_stopped_ends_well_on_a_signal(tmp_path, ros_env):
    """--duration 0 runs until stopped: the signal is its end, so it completes (status 0);
    it could not end with status 0 at all."""
    import signal
    import time
    bag = tmp_path / 'endless'
    proc = subprocess.Popen([sys.executable, '-m', 'vsc_bringup.run', '--duration', '0',
                             '--bag', str(bag), '--progress', '0'], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not (bag / 'endless_0.mcap').exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert 'run completed' in out and 'bag closed' in out


def test_mu_1_is_the_default_run():
    """--mu 1.0 gave the allocator 0.9 where its default, the run without the flag, is 1.0:
    two different runs (115 N m of brake torque apart). Now each node gets its default."""
    from vsc_allocator.allocation import ALLOCATION_SPECS
    from vsc_controller.node import node_specs
    from vsc_plant.sim import SIM_SPECS
    args = run.build_parser().parse_args(['--mu', '1.0'])
    given = dict(a.split(':=') for a in run.overrides_from_flags(args)[1::2])
    default = {'controller.mu': next(s.default for s in node_specs() if s.name == 'mu'),
               'allocator.mu': next(s.default for s in ALLOCATION_SPECS if s.name == 'mu')}
    assert {k: float(given[k]) for k in default} == default
    scenario = run.node_parameter(['--params-file', str(run.scenario_path('paper_step'))],
                                  'mu', None)
    assert float(given['mu']) == scenario
    assert any(s.name == 'mu' for s in SIM_SPECS)
