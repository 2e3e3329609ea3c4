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
    # third-party pip names, unpinned (the pins: requirements/); ROS and tactile packages are
    # package.xml's (rosdep / colcon), not pip's
    install_requires=[
        'setuptools', 'numpy', 'scipy', 'scikit-learn', 'threadpoolctl', 'matplotlib', 'tqdm',
        'distributed',
    ],
    extras_require={
        'test': ['pytest'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description="The paper's experiments: the ICRA 2017 figures, results.json and report, "
                'comparison classifiers.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'reproduce = tactile_experiments.verbs:REPRODUCE',
            'chain-study = tactile_experiments.verbs:CHAIN_STUDY',
            'design = tactile_experiments.verbs:DESIGN',
        ],
    },
)
