"""The report reads the committed reference bags (bags/README.md) and writes its figures."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vsc_bringup.report import load_run, main, paper_metrics

BAGS = Path(__file__).resolve().parents[2] / 'bags'
REFERENCE = ['paper_step_none', 'paper_step_lyapunov_tuned', 'paper_step_lyapunov_paper']


@pytest.mark.parametrize('name', REFERENCE)
def test_reference_bag_is_complete(name):
    run = load_run(BAGS / name)
    assert run.scenario.controller_label.startswith(('uncontrolled', 'lyapunov'))
    assert len(run.t) == 601                     # 6 s at 100 Hz, t = 0 included
    assert not run.notes, run.notes              # no topic missing


def test_report_writes_the_paper_figures_from_reference_bags(tmp_path, capsys):
    assert main([str(BAGS / n) for n in REFERENCE] + ['--out', str(tmp_path)]) == 0
    for fig in ('fig4_yaw_rate', 'fig5_estimates', 'fig6_control', 'fig7_sideslip',
                'brake_torques', 'wheel_slip'):
        png = tmp_path / f'{fig}.png'
        assert png.is_file() and png.stat().st_size > 10_000, fig
    text = (tmp_path / 'report.md').read_text()
    assert '-2.5 uncontrolled, +1.5 controlled' in text   # the paper's values, for comparison
    # and the bags' own, computed from them: each run's final sideslip is in the table
    for n in REFERENCE:
        beta = paper_metrics(load_run(BAGS / n)).beta_final_deg
        assert f'| {beta:.2f} |' in text or f' {beta:.2f} |' in text, (n, beta)
    assert 'paper_step_lyapunov_tuned' in capsys.readouterr().out


def test_reference_runs_show_what_the_controller_does():
    """Passive sideslip near the paper's -2.5 deg; the tuned law reduces it; the paper's gains
    (no friction cap) make it worse (shared/paper/NOTES.md section 7)."""
    none = paper_metrics(load_run(BAGS / 'paper_step_none'))
    tuned = paper_metrics(load_run(BAGS / 'paper_step_lyapunov_tuned'))
    paper = paper_metrics(load_run(BAGS / 'paper_step_lyapunov_paper'))
    assert -3.0 < none.beta_final_deg < -1.5
    assert abs(tuned.beta_final_deg) < abs(none.beta_final_deg)
    assert abs(paper.beta_final_deg) > abs(none.beta_final_deg)


def test_tuned_estimates_fit_the_yaw_row_of_saturated_tyres():
    """Why the tuned run's estimates (about 22,000 / 21,000 N/rad) are not the paper's
    120,000 / 84,000 (README, "The main job"). A step steer with v_d = v excites only the yaw
    row of the design model (eq. 9): one equation for two stiffnesses. The estimates satisfy
    it with the moment the plant's tyres really make (I_z r_dot minus the brakes' moment),
    where the nominal values would give ten times more: at 0.76 g the tyres are far from
    linear (linear tyres with the nominal values would give much more lateral force than
    m a_y). The lateral row is not identified: the estimates' lateral force is far below it."""
    run = load_run(BAGS / 'paper_step_lyapunov_tuned')
    c = run.parameters['controller']
    a, b, iz, m = (c[f'vehicle.{k}'] for k in ('a', 'b', 'yaw_inertia', 'mass'))
    cf_ref, cr_ref = c['lyapunov.cf_ref'], c['lyapunov.cr_ref']
    delta = run.steering_wheel / c['vehicle.steering_ratio']
    alpha_f = delta - (run.v + a * run.r) / run.u          # the design model's slip angles
    alpha_r = -(run.v - b * run.r) / run.u
    tyre_moment = iz * np.gradient(run.r, run.t) - run.yaw_achieved
    settled = (run.t >= 4.0) & np.isfinite(run.cf_hat) & np.isfinite(tyre_moment)
    assert settled.sum() > 150
    for k in np.flatnonzero(settled):
        fitted = a * run.cf_hat[k] * alpha_f[k] - b * run.cr_hat[k] * alpha_r[k]
        nominal = a * cf_ref * alpha_f[k] - b * cr_ref * alpha_r[k]
        assert fitted == pytest.approx(tyre_moment[k], rel=0.05)
        assert nominal > 5.0 * tyre_moment[k] > 0.0
        lateral = m * run.ay[k]
        assert cf_ref * alpha_f[k] + cr_ref * alpha_r[k] > 1.5 * lateral     # saturated
        assert run.cf_hat[k] * alpha_f[k] + run.cr_hat[k] * alpha_r[k] < 0.5 * lateral
