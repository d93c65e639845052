"""The ball-drop experiment's summary, plots and snapshots (launch_scripts/ball_drop.py; the runs
themselves are `cdmp learn`, driven by launch_scripts/ball_drop.sh). Modules: `summary` (pure),
`plots`, `sim` (pybullet replays), `cli`."""
