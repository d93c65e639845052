"""sim_bridge: pybullet iCub under computed-torque control (Eq. 2 of Duan et al.), with a thin rclpy node.

Core modules (no rclpy): config, model, plant, control, scene, rollout, snapshot, bench.
ROS shell: node.
"""

__all__ = ["config", "model", "plant", "control", "scene", "rollout", "snapshot"]
