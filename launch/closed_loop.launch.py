"""Launch the closed loop: simulator (control external), controller, identifier, recorder.

For a real ROS 2 Jazzy install (``colcon build``, then
``ros2 launch reentry_id_ros closed_loop.launch.py``); untested in this repository's CI (the PyPI
wheels it runs on carry no ``launch`` / ``launch_ros``; ``reentry-id demo --closed-loop`` runs
the same nodes). The nodes take their parameters from
``share/reentry_id_ros/config/<node>.yaml``; ``vehicle:=<file>`` (default the damaged elevon of
``config/vehicles/``), ``wind:=strong`` or ``seed:=2`` override the simulator's. The recorder
also records the controller's commands and gains. DDS discovery follows the caller's
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE (``LOCALHOST`` keeps the traffic on the machine).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

#: What the recorder records in the closed loop: the contract's default topics and the loop's.
TOPICS = ['/reentry/states', '/reentry/controls', '/reentry/wind', '/reentry/imu',
          '/reentry/truth_parameters', '/reentry/estimated_parameters',
          '/reentry/fused_parameters', '/reentry/identifier/status',
          '/reentry/surface_commands', '/reentry/controller/gains']


def generate_launch_description():
    """Recorder, identifier and controller first; the simulator waits for them."""
    share = get_package_share_directory('reentry_id_ros')
    config = os.path.join(share, 'config')

    def params(node):
        return os.path.join(config, f'{node}.yaml')

    return LaunchDescription([
        DeclareLaunchArgument('vehicle', default_value=os.path.join(
            config, 'vehicles', 'damaged_elevon.yaml'), description='vehicle file'),
        DeclareLaunchArgument('wind', default_value='normal',
                              description='wind level: none, normal or strong'),
        DeclareLaunchArgument('seed', default_value='1', description='seed of the flight'),
        Node(package='reentry_id_ros', executable='recorder', name='recorder',
             parameters=[params('recorder'), {'topics': TOPICS}], output='screen'),
        Node(package='reentry_id_ros', executable='identifier', name='identifier',
             parameters=[params('identifier')], output='screen'),
        Node(package='reentry_id_ros', executable='controller', name='controller',
             parameters=[params('controller')], output='screen'),
        Node(package='reentry_id_ros', executable='simulator', name='simulator',
             parameters=[params('simulator'), {
                 'control': 'external', 'vehicle': LaunchConfiguration('vehicle'),
                 'wind': LaunchConfiguration('wind'), 'seed': LaunchConfiguration('seed'),
                 'wait_for_subscribers': 2, 'wait_for_imu_subscribers': 2}],
             output='screen'),
    ])
