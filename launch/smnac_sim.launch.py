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

The nodes and their parameters are the rows of smnac_ros.graph.table (launch_nodes of the
launch arguments): the table ``smnac demo`` starts its processes from, so that the two cannot
drift apart. Without a ROS install, ``smnac demo`` starts the same graph.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from smnac_ros.graph.table import LAUNCH_ARGUMENTS, launch_nodes


def _value(value):
    """Return a parameter value for a Node action (a string stays a string, also when empty)."""
    return ParameterValue(value, value_type=str) if isinstance(value, str) else value


def _nodes(context):
    """Return the Node actions of the graph's rows for the launch arguments given."""
    values = {a.name: LaunchConfiguration(a.name).perform(context) for a in LAUNCH_ARGUMENTS}
    return [
        Node(package='smnac_ros', executable=row.executable, name=row.name,
             namespace=row.namespace, output='screen', remappings=list(row.remappings),
             parameters=[PathJoinSubstitution([FindPackageShare('smnac_ros'), 'config',
                                               row.config]),
                         {key: _value(value) for key, value in row.parameters.items()}])
        for row in launch_nodes(values)]


def generate_launch_description():
    """Return the launch arguments and the four nodes of the graph."""
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
         for a in LAUNCH_ARGUMENTS] + [OpaqueFunction(function=_nodes)])
