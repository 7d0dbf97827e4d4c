from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'mi_controller'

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
    description=('Closed-loop primitive tracking controller: eq. 2 state feedback blended with '
                 'L1 guidance, and its node.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mi_controller_node = mi_controller.controller_node:main',
        ],
    },
)
