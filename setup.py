from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rcac_friction_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/sweeps', glob('config/sweeps/*.yaml')),
    ],
    package_data={PACKAGE: ['py.typed']},
    include_package_data=True,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rcac_friction_ros developers',
    maintainer_email='dev@rcac-friction.invalid',
    description='RCAC of mass-spring systems with unknown hysteretic contact friction',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rcac-sim = rcac_friction_ros.cli.sim:main',
            'rcac-friction = rcac_friction_ros.cli.friction_tool:main',
            'rcac-analyze = rcac_friction_ros.cli.analyze:main',
            'rcac-recover = rcac_friction_ros.cli.recover:main',
            'rcac-warm-up = rcac_friction_ros.cli.warm_up:main',
            'rcac-sweep = rcac_friction_ros.cli.sweep:main',
            'rcac-settings = rcac_friction_ros.cli.settings:main',
            'rcac-set = rcac_friction_ros.nodes.set_client:main',
            'plant_simulator = rcac_friction_ros.nodes.startup:plant_simulator',
            'rcac_controller = rcac_friction_ros.nodes.startup:rcac_controller',
            'command_generator = rcac_friction_ros.nodes.startup:command_generator',
            'mcap_recorder = rcac_friction_ros.nodes.startup:mcap_recorder',
            'mcap_replay = rcac_friction_ros.nodes.startup:mcap_replay',
            'live_view = rcac_friction_ros.nodes.startup:live_view',
            'loop_container = rcac_friction_ros.nodes.startup:loop_container',
        ],
    },
)
