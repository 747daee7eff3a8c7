"""The topics, message types and frame ids of a linkedftc bag, named once for the writer
(:mod:`.bag_writer`) and the reader (:mod:`.bag_reader`).

Robots are numbered as in the paper (robot 1 in front); for robot i:

* ``/robot{i}/odom`` — ``nav_msgs/msg/Odometry``, ``header.frame_id = "odom"``,
  ``child_frame_id = "robot{i}/base_link"``: the axle midpoint P_i and the heading theta_i
  (pose), the forward speed v_i and the yaw rate omega_i of that robot (twist, in its body frame);
* ``/robot{i}/joint_states`` — ``sensor_msgs/msg/JointState``, names ``wheel_{i}r, wheel_{i}l``:
  each wheel's angular speed (v_i +- b_i omega_i) / r_i [rad/s] and the torque it delivers
  (effort [N m]; 0 from a failed motor);
* ``/robot{i}/joint_commands`` — ``sensor_msgs/msg/JointState``, the same names: the torque
  the controller commanded (effort), what the monitor's filters (59) take as input;

and ``/reference`` (``geometry_msgs/msg/PoseStamped``, frame ``odom``: x_d, y_d, theta_d),
``/diagnostics`` (``diagnostic_msgs/msg/DiagnosticArray``: the true failure pattern, the
active law of the bank and, where summary.json has one, the run's verdict; published at the
start and at each change).  Stamps are the simulation clock, t = 0 at the start of the run.
"""

from __future__ import annotations

ODOM, JOINT_STATES, JOINT_COMMANDS = "nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState", "sensor_msgs/msg/JointState"
POSE, DIAGNOSTICS = "geometry_msgs/msg/PoseStamped", "diagnostic_msgs/msg/DiagnosticArray"
WORLD_FRAME = "odom"
REFERENCE_TOPIC, DIAGNOSTICS_TOPIC = "/reference", "/diagnostics"
#: The names of the DiagnosticStatus entries of /diagnostics.
TRUE_PATTERN, ACTIVE_LAW, VERDICT = "linkedftc/true_pattern", "linkedftc/active_law", "linkedftc/verdict"


def odom_topic(robot: int) -> str:
    """The odometry topic of robot ``robot`` (1-based)."""
    return f"/robot{robot}/odom"


def joint_states_topic(robot: int) -> str:
    """The wheel joint states topic of robot ``robot`` (1-based)."""
    return f"/robot{robot}/joint_states"


def joint_commands_topic(robot: int) -> str:
    """The wheel torque commands topic of robot ``robot`` (1-based)."""
    return f"/robot{robot}/joint_commands"


def base_frame(robot: int) -> str:
    """The base frame of robot ``robot`` (1-based)."""
    return f"robot{robot}/base_link"


def joint_name(wheel: str) -> str:
    """The joint of wheel ``1r`` (sigma's name): ``wheel_1r``."""
    return f"wheel_{wheel}"
