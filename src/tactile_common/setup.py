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
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='The library every tactile skin node uses: the topic contract, QoS, message '
                'conversions, parameters, diagnostics, the node main, middleware workarounds.',
    license='Apache-2.0',
)
