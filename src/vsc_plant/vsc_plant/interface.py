"""The public interface of the stack: topic names, joint names, frames (no rclpy here).

Users script against these names; they are documented in the README's topic table. Every
node takes them from here so that one edit cannot make two nodes disagree.
"""
from __future__ import annotations

# Topics (REP-103 axes, SI units).
CLOCK = '/clock'                                  # rosgraph_msgs/Clock, from the plant
ODOM = '/vsc/odom'                                # nav_msgs/Odometry, odom -> base_link
IMU = '/vsc/imu'                                  # sensor_msgs/Imu, base_link at the CoM
JOINT_STATES = '/vsc/joint_states'                # sensor_msgs/JointState
WRENCH = '/vsc/controller/wrench'                 # geometry_msgs/WrenchStamped: force.y=Uv, torque.z=Ur
REFERENCE = '/vsc/controller/reference'           # geometry_msgs/TwistStamped: linear.y=v_d, angular.z=r_d
ESTIMATE = '/vsc/controller/estimate'             # geometry_msgs/Vector3Stamped: x=Cf^, y=Cr^ [N/rad]
BRAKE_TORQUE = '/vsc/brake_torque'                # sensor_msgs/JointState: effort = brake torque [N m]
ALLOCATOR_MOMENT = '/vsc/allocator/yaw_moment'    # geometry_msgs/Vector3Stamped: x=achieved, y=shortfall [N m]
DIAGNOSTICS = '/diagnostics'                      # diagnostic_msgs/DiagnosticArray
PARAMETER_EVENTS = '/parameter_events'            # rcl_interfaces/ParameterEvent (every node's)

# Frames (REP-105). base_link is the road-plane vehicle frame (yaw only, ISO 8855's
# intermediate axis system): the body roll is the joint BODY_ROLL, not part of base_link.
ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'

# Joints. Wheel order everywhere in the stack: front-left, front-right, rear-left, rear-right.
WHEELS = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
STEERING_WHEEL = 'steering_wheel'
STEER_JOINTS = ('steer_fl', 'steer_fr')
BODY_ROLL = 'body_roll'       # the sprung mass's roll about base_link's x axis (leans right > 0)
#: /vsc/joint_states' names, in the plant's order (consumers look joints up by name).
PLANT_JOINTS = (STEERING_WHEEL, *STEER_JOINTS, *WHEELS, BODY_ROLL)
