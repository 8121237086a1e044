"""ament_python package setup for reentry_id_ros."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'reentry_id_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # Fast DDS profile the nodes load (reentry_id_ros/nodes/processes.py: use_fastdds_profiles).
    package_data={package_name: ['nodes/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/vehicles', glob('config/vehicles/*.yaml')),
        ('share/' + package_name + '/config/sensors', glob('config/sensors/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/docs', glob('docs/*.md')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='reentry_id_ros developers',
    maintainer_email='dev@reentry-id.invalid',
    description='In-flight Winged-Cone aerodynamic identification with LFPIO, as ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'reentry-id = reentry_id_ros.commands.cli:main',
            'simulator = reentry_id_ros.nodes.simulator:entry_point',
            'recorder = reentry_id_ros.nodes.recorder:entry_point',
            'identifier = reentry_id_ros.nodes.identifier:entry_point',
            'player = reentry_id_ros.nodes.player:entry_point',
            'estimate_listener = reentry_id_ros.nodes.estimate_listener:main',
            'controller = reentry_id_ros.nodes.controller:main',
        ],
    },
)
