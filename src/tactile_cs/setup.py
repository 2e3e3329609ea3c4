from setuptools import find_packages, setup

package_name = 'tactile_cs'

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
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'PyWavelets', 'PyYAML'],
    extras_require={
        'test': ['pytest', 'hypothesis'],
        'bench': ['pylops', 'spgl1'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='Scrambled Block Hadamard Ensemble measurements as tactile skin hardware would '
                'take them, and wavelet-sparse recovery of the full image.',
    license='Apache-2.0',
    entry_points={
        'tactile.nodes': [
            'compressor_node = tactile_cs.nodes.compressor_node:CompressorNode',
            'recovery_node = tactile_cs.nodes.recovery_node:RecoveryNode',
        ],
        'console_scripts': [
            'compressor_node = tactile_cs.nodes:compressor_node_main',
            'recovery_node = tactile_cs.nodes:recovery_node_main',
        ],
    },
)
