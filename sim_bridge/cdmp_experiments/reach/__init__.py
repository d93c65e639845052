"""Reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b), node + sim bridge over DDS.

Modules: `common` (the goal, the paper's figures, the node's limits and coupling settings), `board`
(the board and pybullet replays), `rig` (the ROS side: client, services, recording), `metrics` and
`summary` (pure: ripple, online and latency figures, the summary), `plots`, `online` (the online
closed loop and the loop latency), `run` (the experiment's steps), `cli` (the command line of
launch_scripts/reach_e2e.py).
"""
