"""The report reads the committed reference bags (bags/README.md) and writes its figures."""
from __future__ import annotations

from pathlib import Path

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
