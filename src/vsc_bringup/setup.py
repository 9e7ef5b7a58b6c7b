"""ament_python package vsc_bringup: also installable with plain pip (see the top-level README)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'vsc_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['config/*.yaml', 'config/*.xml', 'config/scenarios/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob(package_name + '/config/*.yaml')
         + glob(package_name + '/config/*.xml')),
        ('share/' + package_name + '/config/scenarios',
         glob(package_name + '/config/scenarios/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='VSC maintainers',
    maintainer_email='vsc-maintainers@example.org',
    description='Launch-free bring-up of the VSC stack: run, record, replay, report.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'vsc_run = vsc_bringup.run:main',
            'vsc_replay = vsc_bringup.replay:main',
            'vsc_bag = vsc_bringup.bag.cli:main',
            'vsc_report = vsc_bringup.report:main',
            'vsc_evaluate = vsc_bringup.evaluate:main',
        ],
    },
)
