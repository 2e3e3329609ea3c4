from setuptools import find_packages, setup

package_name = 'tactile_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'tactile_common.ros.middleware': ['*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=['setuptools', 'numpy', 'numba', 'pydantic'],
    extras_require={
        'test': ['pytest'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='The library every tactile skin node uses: the topic contract, QoS, message '
                'conversions, parameters, diagnostics, the node main, middleware workarounds.',
    license='Apache-2.0',
)
