"""The packages are real ament_python packages: colcon builds them into the layout that
``ros2 run`` uses (install/<pkg>/lib/<pkg>/<exe>, the ament index marker, package.xml and the
parameter files under share/<pkg>), and a node runs from there.

colcon comes from PyPI (colcon-common-extensions with ros-jazzy-ament-package), so this runs
without a ROS install.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = {
    'vsc_plant': ['plant'],
    'vsc_controller': ['controller'],
    'vsc_allocator': ['allocator'],
    'vsc_bringup': ['vsc_run', 'vsc_replay', 'vsc_bag', 'vsc_report'],
}


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    colcon = Path(sys.executable).with_name('colcon')
    if not colcon.exists():
        pytest.skip('colcon is not installed in this environment')
    base = tmp_path_factory.mktemp('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', str(base / 'log'), 'build', '--base-paths', str(REPO / 'src'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return base / 'install'


def test_colcon_install_layout(install):
    for pkg, exes in PACKAGES.items():
        for exe in exes:
            path = install / pkg / 'lib' / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), path
        assert (install / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).is_file()
        assert (install / pkg / 'share' / pkg / 'package.xml').is_file()
    config = install / 'vsc_plant' / 'share' / 'vsc_plant' / 'config'
    assert {'vehicle_sedan.yaml', 'vehicle_oversteer.yaml'} <= {p.name for p in config.iterdir()}
    # the Fast DDS profile of the bring-up tools: in share/ and beside the module that finds it
    profile = 'fastdds_discovery.xml'
    assert (install / 'vsc_bringup' / 'share' / 'vsc_bringup' / 'config' / profile).is_file()
    assert list((install / 'vsc_bringup').glob(f'lib/python*/site-packages/vsc_bringup/config/{profile}'))


@pytest.mark.ros
def test_plant_runs_from_the_install_tree(install, ros_env):
    """What `ros2 run vsc_plant plant --ros-args ...` does after `source install/setup.bash`."""
    exe = install / 'vsc_plant' / 'lib' / 'vsc_plant' / 'plant'
    script = (f'source {install}/setup.bash && '
              'python3 -c "import ament_index_python as a, vsc_plant; '
              "print(a.get_package_prefix('vsc_plant')); print(vsc_plant.__file__)\" && "
              f'{exe} --ros-args -p duration:=0.05 -p peer_wait:=0.1')
    env = dict(ros_env)
    env['PATH'] = f'{Path(sys.executable).parent}{os.pathsep}{env.get("PATH", "")}'
    result = subprocess.run(['bash', '-c', script], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    prefix, module = result.stdout.splitlines()[:2]
    assert Path(prefix) == install / 'vsc_plant'
    assert Path(module).is_relative_to(install)
    assert 'finished at t = 0.050 s' in result.stderr


@pytest.mark.ros
def test_bad_parameter_exits_with_status_2_and_names_it(install, ros_env):
    exe = install / 'vsc_plant' / 'lib' / 'vsc_plant' / 'plant'
    result = subprocess.run(
        ['bash', '-c', f'source {install}/setup.bash && {exe} --ros-args -p vehicle.mass:=-1.0'],
        capture_output=True, text=True, env=ros_env, timeout=120)
    assert result.returncode == 2
    assert "'vehicle.mass'" in result.stderr


