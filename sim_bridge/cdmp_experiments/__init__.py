"""The paper's experiments and the benchmarks as importable, typed code; `launch_scripts/*.py` are
their command lines (argument parsing and a call).

* `reach`: reaching with link obstacle avoidance, node + sim bridge over DDS (reach_e2e.py);
* `ball_drop`: summary, plots and snapshots of the PI² ball-drop runs (ball_drop.py);
* `robot_demo`: the node on another URDF arm, end to end (robot_demo.py);
* `bench_latency`, `bench_learning`, `bench_vs_python`, `discovery_stress`: the benchmarks and
  the discovery stress test (the scripts of the same names);
* `report`: every summary.json of a results folder into REPORT.md (report.py).

Pure parts (summaries, metrics, tables) take plain data and are tested without DDS in
sim_bridge/tests/test_experiments_*.py.
"""
