"""signals.load_run and vsc_report on synthetic bags written with the project's BagWriter."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

pytest.importorskip('rclpy.serialization')

from report_synth import DEG, piecewise, plant_params, swd_angle, write_bag  # noqa: E402
from vsc_bringup import metrics as mt  # noqa: E402
from vsc_bringup import report  # noqa: E402
from vsc_bringup.signals import (FMVSS_TOPICS, flatten_parameters, load_run,  # noqa: E402
                                 ScenarioInfo)

FS = 100.0
T_PAPER = np.round(np.arange(0.0, 4.0, 1.0 / FS), 9)
U = 22.0
RE, TF, TR = 0.31, 1.5, 1.6            # stored in plant_params()
PNG = b'\x89PNG\r\n\x1a\n'


def paper_signals(controlled: bool) -> dict:
    t = T_PAPER
    on = t >= 1.0
    v_end = 0.4 if controlled else -0.6
    r = np.where(on, 0.32, 0.0)
    sig = {
        'u': np.full_like(t, U),
        'v': np.where(on, v_end * np.clip(t - 1.0, 0.0, 1.0), 0.0),
        'r': r,
        # heading passes +pi at about t = 1.4 s: must come back unwrapped
        'psi': np.where(on, 3.0 + 0.35 * (t - 1.0), 3.0),
        'phi': 0.02 * np.sin(t), 'phi_dot': 0.02 * np.cos(t),
        'ay': r * U,
        'swa': np.where(on, 80 * DEG, 0.0),
        'x': U * t,
    }
    # wheel centre speeds u -/+ r t/2; FL at 10 % braking slip, the others free rolling
    vx = np.column_stack([U - r * TF / 2, U + r * TF / 2, U - r * TR / 2, U + r * TR / 2])
    omega = vx / RE
    omega[:, 0] *= np.where(on, 0.9, 1.0)
    sig['omega'] = omega
    sig['brake'] = np.column_stack([np.where(on, 500.0, 0.0), np.zeros_like(t),
                                    np.where(on, 250.0, 0.0), np.zeros_like(t)])
    if controlled:
        sig.update({
            'Uv': np.where(on, -300.0, 0.0), 'Ur': np.where(on, 1500.0, 0.0),
            'r_d': np.where(on, 0.30, 0.0), 'v_d': sig['v'],
            'cf': np.where(on, 120_000.0 * (1.0 - np.exp(-(t - 1.0) / 0.5)), 0.0),
            'cr': np.where(on, 84_000.0 * (1.0 - np.exp(-(t - 1.0) / 0.25)), 0.0),
            'V': np.exp(-t),
            'brake_cmd': np.column_stack([np.full_like(t, 100.0), np.full_like(t, 200.0),
                                          np.full_like(t, 300.0), np.full_like(t, 400.0)]),
            'achieved': np.where(on, 1400.0, 0.0), 'shortfall': np.where(on, 100.0, 0.0),
        })
    return sig


@pytest.fixture(scope='module')
def paper_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('paper')
    steer = dict(maneuver='step', amplitude_deg=80.0, start_time=1.0)
    ctl = write_bag(root / 'controlled', T_PAPER, paper_signals(True), controller=True,
                    skip_last_controller=True,
                    brake_name_order=('wheel_rr', 'wheel_fl', 'wheel_rl', 'wheel_fr'),
                    params={'plant': plant_params(**steer),
                            'controller': {'controller.type': 'lyapunov',
                                           'controller.preset': 'paper'}})
    unc = write_bag(root / 'uncontrolled', T_PAPER, paper_signals(False),
                    params={'plant': plant_params(**steer),
                            'controller': {'controller.type': 'none'}})
    bare = write_bag(root / 'no_params', T_PAPER, paper_signals(False))
    return ctl, unc, bare


def test_a_bag_from_before_the_roll_joint_reads_the_roll_from_the_odometry(tmp_path):
    """Up to December 2026 the plant put the roll in the odometry (q_z(psi) q_x(phi), twist
    angular.x) and had no body_roll joint: such a bag still gives the roll, and says so."""
    t = T_PAPER
    bag = write_bag(tmp_path / 'legacy', t, paper_signals(False), legacy_roll=True)
    run = load_run(bag)
    assert run.phi == pytest.approx(0.02 * np.sin(t), abs=1e-12)
    assert run.phi_dot == pytest.approx(0.02 * np.cos(t), abs=1e-12)
    assert run.psi == pytest.approx(np.where(t >= 1.0, 3.0 + 0.35 * (t - 1.0), 3.0), abs=1e-9)
    assert any('no body_roll joint' in note for note in run.notes)
    # the plant's layout: the odometry's orientation has no roll, the joint has it
    new = load_run(write_bag(tmp_path / 'new', t, paper_signals(False)))
    assert new.phi == pytest.approx(run.phi, abs=1e-12)


def test_load_run_aligns_every_topic_on_the_plant_stamps(paper_bags):
    ctl, unc, _ = paper_bags
    run = load_run(ctl)
    t = T_PAPER
    assert run.t == pytest.approx(t, abs=1e-9)
    assert run.base_topic == '/vsc/odom'
    assert run.u == pytest.approx(np.full_like(t, U))
    assert run.beta[-1] == pytest.approx(math.atan2(0.4, U))
    # orientation q = q_z(psi) back to psi (unwrapped through +pi); roll from body_roll
    assert run.psi == pytest.approx(np.where(t >= 1.0, 3.0 + 0.35 * (t - 1.0), 3.0), abs=1e-9)
    assert run.phi == pytest.approx(0.02 * np.sin(t), abs=1e-12)
    assert run.phi_dot == pytest.approx(0.02 * np.cos(t), abs=1e-12)
    assert not any('body_roll' in note for note in run.notes)
    assert run.steering_wheel[-1] == pytest.approx(80 * DEG)
    assert run.ay[-1] == pytest.approx(0.32 * U)
    # geometry from the stored parameters, and the slip of the braked front-left wheel
    assert (run.vehicle.rolling_radius, run.vehicle.track_front, run.vehicle.track_rear) == \
        (RE, TF, TR) and run.vehicle.from_bag
    assert run.kappa[-1] == pytest.approx([-0.1, 0.0, 0.0, 0.0], abs=1e-9)
    assert run.brake_applied[-1] == pytest.approx([500.0, 0.0, 250.0, 0.0])
    # controller topics; brake commands by wheel name whatever the message's name order
    assert run.brake_cmd[0] == pytest.approx([100.0, 200.0, 300.0, 400.0])
    assert run.Ur[200] == 1500.0 and run.Uv[200] == -300.0 and run.r_d[200] == 0.30
    assert run.yaw_achieved[200] == 1400.0 and run.yaw_shortfall[200] == 100.0
    assert run.lyapunov_V[0] == pytest.approx(1.0)
    # the last state has no answer in this bag: NaN there, nothing shifted
    assert math.isnan(run.Ur[-1]) and math.isnan(run.cf_hat[-1])
    assert run.scenario.controller_label == 'lyapunov (paper)'
    assert run.scenario.maneuver == 'step' and run.steer_start == 1.0
    assert run.label == 'lyapunov (paper), sedan'
    plant_only = load_run(unc)
    assert plant_only.Ur is None and plant_only.cf_hat is None and plant_only.brake_cmd is None
    assert plant_only.scenario.controlled is False


def test_load_run_without_parameters_or_topics(paper_bags):
    _, _, bare = paper_bags
    run = load_run(bare)
    assert run.scenario.maneuver is None and not run.vehicle.from_bag
    assert run.vehicle.rolling_radius == 0.304       # sedan defaults
    assert run.steer_start == pytest.approx(1.0)      # from the steering-wheel angle
    assert run.notes
    only_clock = load_run(bare, topics=['/clock'])
    assert only_clock.base_topic == '/clock' and only_clock.n == T_PAPER.size
    assert np.isnan(only_clock.u).all() and np.isnan(only_clock.ay).all()


def test_paper_metrics_on_the_synthetic_pair(paper_bags):
    ctl, unc, _ = paper_bags
    m_ctl = report.paper_metrics(load_run(ctl))
    m_unc = report.paper_metrics(load_run(unc))
    assert m_unc.controlled is False and m_ctl.controlled is True
    assert m_unc.beta_final_deg == pytest.approx(math.degrees(math.atan2(-0.6, U)))
    assert m_ctl.beta_final_deg == pytest.approx(math.degrees(math.atan2(0.4, U)))
    # r - r_d = 0.02 rad/s from the start of steer on
    assert m_ctl.track_rms_deg_s == pytest.approx(math.degrees(0.02))
    assert m_ctl.track_max_deg_s == pytest.approx(math.degrees(0.02))
    assert m_unc.track_rms_deg_s is None
    # first-order approach: within 10 % after tau ln 10 (0.5 s and 0.25 s), on a 10 ms grid
    assert m_ctl.cf_settle_s == pytest.approx(0.5 * math.log(10.0), abs=0.011)
    assert m_ctl.cr_settle_s == pytest.approx(0.25 * math.log(10.0), abs=0.011)
    assert m_ctl.ur_peak == 1500.0 and m_ctl.uv_peak == -300.0
    assert m_ctl.brake_cmd_peak == (100.0, 200.0, 300.0, 400.0)
    assert m_ctl.slip_min[0] == pytest.approx(-0.1)
    assert m_ctl.lyapunov.vdot_max < 0.0


def test_vsc_report_writes_the_figures_and_the_table(paper_bags, tmp_path, capsys):
    ctl, unc, _ = paper_bags
    out = tmp_path / 'out'
    assert report.main([str(unc), str(ctl), '--out', str(out)]) == 0
    for name in ('fig4_yaw_rate', 'fig5_estimates', 'fig6_control', 'fig7_sideslip',
                 'brake_torques', 'wheel_slip', 'lyapunov'):
        data = (out / f'{name}.png').read_bytes()
        assert data[:8] == PNG and len(data) > 20_000, name
    text = (out / 'report.md').read_text()
    assert '`controlled`' in text and '`uncontrolled`' in text
    assert '-2.5 uncontrolled, +1.5 controlled' in text          # the paper's values
    assert f'{math.degrees(math.atan2(-0.6, U)):.2f}' in text    # our final sideslip
    assert '120,000' in text and '84,000' in text                # the truth, for comparison
    final_cf = report.paper_metrics(load_run(ctl)).cf_final        # and the bag's estimate
    assert f'{final_cf:,.0f}' in text
    assert '![fig4_yaw_rate](fig4_yaw_rate.png)' in text
    printed = capsys.readouterr().out
    assert 'final sideslip' in printed and 'paper reports' in printed


def test_vsc_report_refuses_a_missing_bag(tmp_path, capsys):
    assert report.main([str(tmp_path / 'nope')]) == 2


# ------------------------------------------------------------------------------- FMVSS

FS_F = 200.0
T_SWD = np.round(np.arange(0.0, 5.5, 1.0 / FS_F), 9)
A_TRUE = 20.0                  # deg: the synthetic car's a_y is 0.015 g per degree


def sis_bag(path, direction: int):
    t = np.round(np.arange(0.0, 12.0, 1.0 / FS_F), 9)
    swa = direction * np.clip(13.5 * (t - 1.0), 0.0, 135.0) * DEG
    ay = np.clip(0.015 * mt.G * swa / DEG, -0.8 * mt.G, 0.8 * mt.G)
    return write_bag(path, t, {'u': np.full_like(t, 22.2), 'swa': swa, 'ay': ay},
                     params={'plant': plant_params(maneuver='slow_increase',
                                                   amplitude_deg=direction * 135.0,
                                                   start_time=1.0),
                             'controller': {'controller.type': 'none'}})


def swd_bag(path, amp_deg: float, stable: bool, controller: str = 'pi',
            speed_kmh: float = 80.0):
    """A first-steer-left run: the yaw rate either decays before COS + 1 s or stays."""
    t = T_SWD
    cos = 1.0 + 1.0 / 0.7 + 0.5
    tail = [(cos + 0.6, 0.0)] if stable else [(cos + 2.5, -19.0)]
    yaw = piecewise([(1.0, 0.0), (1.45, 15.0), (1.95, 0.0), (2.3, -20.0), (2.5, -20.0),
                     *tail])(t) * DEG
    ay = np.where(t >= 1.0, 4.0, 0.0)            # 4 * 1.07^2 / 2 = 2.29 m: responsive
    sig = {'u': np.full_like(t, speed_kmh / 3.6), 'swa': swd_angle(t, amp_deg * DEG), 'r': yaw,
           'ay': ay}
    return write_bag(path, t, sig, params={
        'plant': plant_params(maneuver='sine_with_dwell', amplitude_deg=amp_deg,
                              start_time=1.0, frequency=0.7, dwell=0.5),
        'controller': {'controller.type': controller}})


@pytest.fixture(scope='module')
def fmvss_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('fmvss')
    return {
        'sis': [sis_bag(root / 'sis_left', 1), sis_bag(root / 'sis_right', -1)],
        'pass': swd_bag(root / 'swd_100', 100.0, True),
        'fail': swd_bag(root / 'swd_110', 110.0, False),
    }


def test_evaluate_fmvss_finds_A_and_judges_the_runs(fmvss_bags):
    bags = [*fmvss_bags['sis'], fmvss_bags['pass'], fmvss_bags['fail']]
    results = report.evaluate_fmvss(bags)
    sis = [r for r in results if r.sis is not None]
    assert sorted(r.direction for r in sis) == ['left', 'right']
    assert all(r.sis.A_deg == pytest.approx(math.copysign(A_TRUE, r.sis.direction), abs=0.1)
               for r in sis)
    swd = {r.amplitude_deg: r for r in results if r.swd is not None}
    assert set(swd) == {100.0, 110.0}
    ok, bad = swd[100.0], swd[110.0]
    assert ok.A_deg == pytest.approx(A_TRUE, abs=0.1)
    assert ok.swd.multiple_of_A == pytest.approx(5.0, abs=0.03)
    assert ok.swd.ratio_1s == pytest.approx(0.0, abs=0.01) and ok.passed is True
    assert ok.swd.displacement == pytest.approx(4.0 * 1.07 ** 2 / 2, abs=0.05)
    assert bad.swd.ratio_1s > 0.9 and bad.swd.pass_1s is False and bad.passed is False
    assert abs(ok.entry_speed_kmh - 80.0) < 1e-6
    (group,) = report.fmvss_groups(results)
    assert group.vehicle == 'sedan' and group.controller == 'pi'
    assert group.verdict == 'FAIL' and group.failed == [bad]
    assert group.expected == mt.swd_amplitudes(group.A_deg)


def test_group_verdicts_incomplete_and_undetermined(fmvss_bags):
    only_pass = report.evaluate_fmvss([*fmvss_bags['sis'], fmvss_bags['pass']])
    (g,) = report.fmvss_groups(only_pass)
    assert g.verdict == 'INCOMPLETE'
    assert 100.0 not in g.missing['left'] and 30.0 in g.missing['left']
    assert g.missing['right'] == g.expected
    (g,) = report.fmvss_groups(report.evaluate_fmvss([fmvss_bags['pass']]))
    assert g.A_deg is None and g.verdict == 'UNDETERMINED'
    # A given by the caller instead of the slowly-increasing-steer bags
    (r,) = report.evaluate_fmvss([fmvss_bags['pass']], A_deg=25.0)
    assert r.swd.multiple_of_A == pytest.approx(4.0) and r.swd.displacement_applies is False


def test_a_run_entered_outside_80_2_kmh_counts_neither_way(fmvss_bags, tmp_path):
    """S7.9.2: the sine with dwell is entered at 80 +- 2 km/h. A run at 77.5 km/h that would
    pass is not valid: its verdict is undetermined, and so is the group's."""
    slow = swd_bag(tmp_path / 'swd_100_slow', 100.0, True, speed_kmh=77.5)
    results = report.evaluate_fmvss([*fmvss_bags['sis'], slow])
    (r,) = [r for r in results if r.swd is not None]
    assert r.swd.passed is True and r.valid is False and r.passed is None
    assert any('outside 80 ± 2 km/h' in n for n in r.notes)
    (g,) = report.fmvss_groups(results)
    assert g.verdict == 'UNDETERMINED'


def test_fmvss_table_and_report_files(fmvss_bags, tmp_path):
    bags = [*fmvss_bags['sis'], fmvss_bags['pass'], fmvss_bags['fail']]
    results = report.evaluate_fmvss(bags)
    table = report.fmvss_table(results)
    assert '**FAIL**' in table and 'S5.2.1' in table and '20.0' in table
    assert report.fmvss_table(bags) == table                     # from the bag folders too
    md = report.write_fmvss_report(results, tmp_path)
    assert md.name == 'fmvss.md' and '**FAIL**' in md.read_text()
    for name in ('fmvss_yaw_rate_ratio', 'fmvss_lateral_displacement', 'fmvss_yaw_rate_sedan_pi'):
        data = (tmp_path / f'{name}.png').read_bytes()
        assert data[:8] == PNG and len(data) > 20_000, name


def test_vsc_report_sorts_paper_and_fmvss_bags(paper_bags, fmvss_bags, tmp_path, capsys):
    out = tmp_path / 'mixed'
    args = [str(paper_bags[1]), *map(str, fmvss_bags['sis']), str(fmvss_bags['pass']),
            '--out', str(out)]
    assert report.main(args) == 0
    text = (out / 'report.md').read_text()
    assert 'Paper reproduction' in text and 'FMVSS No. 126' in text
    assert '`uncontrolled`' in text and 'swd_100' in text
    assert (out / 'fmvss.md').is_file() and (out / 'fig7_sideslip.png').is_file()


def test_parameters_of_a_multi_process_run(tmp_path):
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'steer': {'maneuver': 'sine_with_dwell', 'amplitude_deg': 180.0},
        'vehicle': {'preset': 'oversteer'}, 'controller': {'type': 'pi'}}}}))
    stored = {'ros_args': ['--ros-args', '--params-file', str(scenario),
                           '-p', 'steer.amplitude_deg:=90.0'], 'processes': True}
    info = ScenarioInfo.from_parameters(flatten_parameters(stored))
    assert info.maneuver == 'sine_with_dwell' and info.amplitude_deg == 90.0
    assert info.vehicle_preset == 'oversteer' and info.controller_type == 'pi'


def test_fmvss_loading_decodes_only_what_it_needs(fmvss_bags):
    run = load_run(fmvss_bags['pass'], topics=FMVSS_TOPICS)
    assert '/clock' not in run.counts and run.counts['/vsc/odom'] == T_SWD.size


def test_a_controller_that_does_not_adapt_has_no_estimates_in_the_paper_table(tmp_path):
    """The estimate topic of the PI controller carries zeros by definition: the table shows
    '—' for its estimates, their settling and V, not 'final Cf^ 0' and 'not within at end'
    (the same zeros from a Lyapunov run are data and are shown)."""
    sig = {k: v for k, v in paper_signals(True).items()
           if k not in ('cf', 'cr', 'V')}                  # zeros, as the PI node publishes
    steer = dict(maneuver='step', amplitude_deg=80.0, start_time=1.0)
    runs = {}
    for ctype in ('pi', 'lyapunov'):
        path = write_bag(tmp_path / ctype, T_PAPER, sig, controller=True,
                         params={'plant': plant_params(**steer),
                                 'controller': {'controller.type': ctype}})
        runs[ctype] = report.paper_metrics(load_run(path))
    pi, lyap = runs['pi'], runs['lyapunov']
    assert (pi.cf_final, pi.cr_final, pi.cf_settle_s, pi.lyapunov) == (None, None, None, None)
    assert lyap.cf_final == 0.0 and lyap.cf_settle_s is not None
