from setuptools import find_packages, setup

package_name = 'tactile_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['catalogues/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=[
        'setuptools', 'numpy', 'scipy', 'numba', 'matplotlib', 'tqdm', 'PyYAML', 'trimesh',
        'rosbags',
    ],
    extras_require={
        'test': ['pytest', 'mcap-ros2-support'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='BubbleTouch-style quasi-static tactile array simulator, the ICRA 2017 datasets '
                'as rosbag2, and the raw taxel image publisher.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'generate = tactile_sim.verbs:GENERATE',
        ],
        'tactile.nodes': [
            'simulator_node = tactile_sim.nodes.simulator_node:SimulatorNode',
        ],
        'console_scripts': [
            'simulator_node = tactile_sim.nodes:simulator_node_main',
        ],
    },
)
