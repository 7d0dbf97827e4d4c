"""Print a pinned requirements list of the running venv, for requirements.lock.

The ROS wheels (`ros-<pkg>`) also register a distribution named after the bare ROS package
(`rclpy`, `std_msgs`, ...) that is not on PyPI; those and the workspace packages are left out.
"""

from importlib import metadata


def main() -> None:
    dists = {d.metadata['Name']: d.version for d in metadata.distributions()}
    normal = {name.lower().replace('_', '-') for name in dists}
    print('# Pinned, complete dependency set, made by `make lock` from requirements.in.')
    for name in sorted(dists, key=str.lower):
        key = name.lower().replace('_', '-')
        if key.startswith('mi-') or key in ('pip', 'setuptools'):
            continue
        if not key.startswith('ros-') and f'ros-{key}' in normal:
            continue
        print(f'{name}=={dists[name]}')


if __name__ == '__main__':
    main()
