from setuptools import find_packages, setup

package_name = 'tactile_driver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=['setuptools', 'numpy', 'pyserial'],
    extras_require={
        'test': ['pytest', 'hypothesis'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='Serial tactile skin driver: a CRC-checked binary frame format, device-to-ROS '
                'time mapping, reconnects, per-taxel calibration with a tare service, '
                'skin-side compressed measurements.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'tare = tactile_driver.verbs:TARE',
        ],
        'tactile.nodes': [
            'serial_driver_node = tactile_driver.nodes.serial_driver_node:SerialDriverNode',
        ],
        'console_scripts': [
            'serial_driver_node = tactile_driver.nodes:serial_driver_node_main',
        ],
    },
)
