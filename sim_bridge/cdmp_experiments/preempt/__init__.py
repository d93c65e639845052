"""Preemption in the simulator (issue 25, item 7): goals, a limit change and a cancel while the arm
moves, judged on the reference the bridge actually follows at 1 kHz (its reference log).

Modules: `schedule` (the seeded stimulus, pure), `metrics` (the figures from the reference log,
pure), `published` (the node's trajectories as received: points, their interpolation, handovers;
pure), `summary` (summary.json, pure), `plots` (the velocity figure), `run` (the ROS side: bridge,
node, goals, limits, cancel), `cli` (the command line of launch_scripts/preempt.py).
"""
