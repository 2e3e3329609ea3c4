from setuptools import find_packages, setup

package_name = 'tactile_experiments'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description="The paper's experiments: the ICRA 2017 figures, results.json and report, "
                'comparison classifiers.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'reproduce = tactile_experiments.verbs:REPRODUCE',
        ],
    },
)
