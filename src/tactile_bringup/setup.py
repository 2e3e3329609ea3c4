from glob import glob

from setuptools import find_packages, setup

package_name = 'tactile_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'tactile_bringup.graphs': ['*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/graphs', glob('tactile_bringup/graphs/*.yaml')),
    ],
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=['setuptools', 'numpy'],
    extras_require={
        'test': ['pytest'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='Bring-up of the tactile skin graph: graph files, params files, the live demo '
                'and a fake serial skin.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'demo = tactile_bringup.verbs:DEMO',
            'fake-device = tactile_bringup.verbs:FAKE_DEVICE',
        ],
        'tactile.graphs': [
            'tactile_bringup = tactile_bringup.graphs',
        ],
    },
)
