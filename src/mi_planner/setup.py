from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'mi_planner'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*')),
    ],
    package_data={PACKAGE: ['data/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Maneuver Interruption maintainers',
    maintainer_email='maintainers@maneuver-interruption.org',
    description=('Maneuver Automaton library, eq. 1 maneuver connections, Hybrid A* and '
                 'Algorithm 1 (maneuver interruption), and the planner node.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mi_planner_node = mi_planner.planner_node:main',
        ],
    },
)
