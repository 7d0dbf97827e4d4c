from setuptools import find_packages, setup

PACKAGE = 'mi_common'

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
        'The ground floor of the Maneuver Interruption packages: node runtime, file helpers, '
        'frames, base errors, the library file identity and the aircraft state codec.'
    ),
    license='Apache-2.0',
)
