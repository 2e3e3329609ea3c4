from setuptools import find_packages, setup

package_name = 'tactile_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    package_data={'tactile_common.viewers': ['static/*.html', 'layouts/*.json']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='Shared ROS 2 glue of the tactile skin stack: the topic contract, QoS, message '
                'conversions, parameters, diagnostics, the node main; bag and graph tools.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            # the one user command: tactile <verb> (verbs in tactile_common/cli/main.py)
            'tactile = tactile_common.cli.main:main',
        ],
    },
)
