"""sim_bridge: a pybullet robot (the iCub, or any URDF arm: config/robots/) under computed-torque
control (Eq. 2 of Duan et al.), with a thin rclpy node.

Core modules (no rclpy): config, model, robots, plant, control, scene, rollout, snapshot, bench.
ROS shell: node.
"""

__all__ = ["config", "model", "robots", "plant", "control", "scene", "rollout", "snapshot"]
