from setuptools import find_packages, setup

package_name = 'tactile_classify'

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
    install_requires=['setuptools', 'numpy', 'scikit-learn', 'rosbags'],
    extras_require={
        'test': ['pytest'],
    },
    zip_safe=False,
    maintainer='Tactile Skin Maintainers',
    maintainer_email='maintainers@tactile-skin.dev',
    description='Soft-margin linear DAGSVM on compressed tactile signals, training, and the '
                'classifier node.',
    license='Apache-2.0',
    entry_points={
        'tactile.verbs': [
            'train = tactile_classify.verbs:TRAIN',
        ],
        'tactile.nodes': [
            'classifier_node = tactile_classify.nodes.classifier_node:ClassifierNode',
        ],
        'console_scripts': [
            'classifier_node = tactile_classify.nodes:classifier_node_main',
        ],
    },
)
