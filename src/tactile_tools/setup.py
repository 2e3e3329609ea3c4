from setuptools import find_packages, setup

package_name = 'tactile_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    package_data={'tactile_tools.viewers': ['static/*.html', 'layouts/*.json']},
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=[
        'setuptools', 'numpy', 'PyYAML', 'rosbags', 'mcap', 'aiohttp', 'foxglove-sdk',
    ],
    extras_require={
        'test': ['pytest', 'websockets', 'playwright'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='User tools of the tactile skin stack: the tactile command (run, record, replay, '
                'inspect, view), the graph runner and the live viewers.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            # the one user command: tactile <verb>; verbs are entry points of every package
            'tactile = tactile_tools.cli.main:console_main',
        ],
        'tactile.verbs': [
            'run = tactile_tools.verbs:RUN',
            'record = tactile_tools.verbs:RECORD',
            'replay = tactile_tools.verbs:REPLAY',
            'inspect = tactile_tools.verbs:INSPECT',
            'view = tactile_tools.verbs:VIEW',
        ],
    },
)
