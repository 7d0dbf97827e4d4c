from setuptools import find_packages, setup

PACKAGE = 'mi_lab'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Maneuver Interruption maintainers',
    maintainer_email='maintainers@maneuver-interruption.org',
    description=(
        'The offline lab of the Maneuver Interruption planner: in-process closed loop, FDM '
        'tracker, experiments, Monte Carlo, pruning, library and connection builders.'
    ),
    license='Apache-2.0',
)
