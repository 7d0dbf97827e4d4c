from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'mi_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    package_data={PACKAGE: ['data/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Maneuver Interruption maintainers',
    maintainer_email='maintainers@maneuver-interruption.org',
    description=('Launch files, parameters, bag record/replay and the mi command line.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mi = mi_bringup.cli:main',
            'mi_bag_recorder = mi_bringup.recorder_node:main',
            'mi_bag_player = mi_bringup.player_node:main',
        ],
    },
)
