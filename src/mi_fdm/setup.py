from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'mi_fdm'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*')),
    ],
    package_data={PACKAGE: ['data/*', 'data/nesc/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Maneuver Interruption maintainers',
    maintainer_email='maintainers@maneuver-interruption.org',
    description=(
        'Nonlinear 6-DOF flight dynamics model of the ZOHD Drift, trim solver, '
        'linearization and the simulator node.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mi_fdm_node = mi_fdm.fdm_node:main',
        ],
    },
)
