"""
The simulated SMNAC graph of Fig. 2 for a full ROS 2 install.

    ros2 launch smnac_ros smnac_sim.launch.py
    ros2 launch smnac_ros smnac_sim.launch.py namespace:=robot1 profile:=pioneer2dx_real
    ros2 launch smnac_ros smnac_sim.launch.py use_sim_time:=false lockstep:=false

Starts pioneer_sim, reference_publisher, kinematic_controller and smnac_controller with the
package's config/*.yaml. Default: lockstep sim time (the sim publishes /clock and advances one
control period per command; cmd_vel is TwistStamped so that stamps match steps). Then switch
the SMNAC in: ros2 service call /smnac_controller/sw1 std_srvs/srv/SetBool "{data: true}".
Only one lockstep sim may publish /clock in a ROS domain: for a second graph in the same
domain pass own_clock:=true (every node then remaps /clock into its namespace).
Without a ROS install, ``smnac demo`` starts the same graph.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = [
    ('namespace', '', 'namespace of the whole graph, e.g. robot1'),
    ('use_sim_time', 'true', 'sim time: the sim publishes /clock, every node follows it'),
    ('lockstep', 'true', 'advance one control period per command (needs use_sim_time)'),
    ('control_period', '0.1', 'lockstep step (s)'),
    ('profile', 'ideal', 'odometry of the simulated robot: ideal or pioneer2dx_real'),
    ('trajectory', 'figure8', 'figure8, ellipse, circle, file or bag'),
    ('trajectory_file', '', 'CSV file for trajectory:=file'),
    ('trajectory_bag', '', 'bag directory whose reference_trajectory trajectory:=bag replays'),
    ('time_scale', '1.0', 'run the trajectory this many times faster'),
    ('sw1_initially_on', 'false', 'start with the SMNAC in the loop'),
    ('own_clock', 'false', 'remap /clock into the namespace (a second sim in the domain)'),
]


def _config(name):
    return PathJoinSubstitution([FindPackageShare('smnac_ros'), 'config', name])


def generate_launch_description():
    """Return the four nodes with their parameter files and launch arguments."""
    arg = {name: LaunchConfiguration(name) for name, _, _ in ARGUMENTS}
    sim_time = ParameterValue(arg['use_sim_time'], value_type=bool)
    lockstep = ParameterValue(arg['lockstep'], value_type=bool)
    start_time = ParameterValue(PythonExpression(
        ["0.0 if '", arg['use_sim_time'], "'.lower() == 'true' else -1.0"]), value_type=float)
    common = {'use_sim_time': sim_time}

    def text(name):  # a string parameter stays a string, also when empty
        return ParameterValue(arg[name], value_type=str)

    def nodes(remappings, condition):
        return [
            Node(package='smnac_ros', executable='pioneer_sim', name='pioneer_sim',
                 namespace=arg['namespace'], output='screen', remappings=remappings,
                 condition=condition,
                 parameters=[_config('pioneer_sim.yaml'), common, {
                     'publish_clock': sim_time, 'lockstep': lockstep,
                     'cmd_vel_stamped': lockstep, 'profile': text('profile'),
                     'control_period': ParameterValue(arg['control_period'],
                                                      value_type=float)}]),
            Node(package='smnac_ros', executable='reference_publisher',
                 name='reference_publisher', namespace=arg['namespace'], output='screen',
                 remappings=remappings, condition=condition,
                 parameters=[_config('reference_publisher.yaml'), common, {
                     'trajectory': text('trajectory'),
                     'trajectory_file': text('trajectory_file'),
                     'trajectory_bag': text('trajectory_bag'),
                     'time_scale': ParameterValue(arg['time_scale'], value_type=float),
                     'start_time': start_time}]),
            Node(package='smnac_ros', executable='kinematic_controller',
                 name='kinematic_controller', namespace=arg['namespace'], output='screen',
                 remappings=remappings, condition=condition,
                 parameters=[_config('kinematic_controller.yaml'), common]),
            Node(package='smnac_ros', executable='smnac_controller', name='smnac_controller',
                 namespace=arg['namespace'], output='screen', remappings=remappings,
                 condition=condition,
                 parameters=[_config('smnac_controller.yaml'), common, {
                     'cmd_vel_stamped': lockstep,
                     'sw1_initially_on': ParameterValue(arg['sw1_initially_on'],
                                                        value_type=bool)}]),
        ]

    # the same four nodes, with /clock as it is or remapped into the namespace
    shared = nodes([], UnlessCondition(arg['own_clock']))
    own = nodes([('/clock', 'clock')], IfCondition(arg['own_clock']))
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, default, description in ARGUMENTS] + shared + own)
