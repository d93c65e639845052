"""Compute the scene geometry of config/scenes.toml once, from the robot model (FK of IK solutions).

    python -m sim_bridge.scenegen [--config config/robot.toml] > /tmp/scenes.toml

Reaching (paper Fig. 4a-b): start = home; the goal posture is the damped-least-squares IK solution
for the end-effector goal ([reaching] goal_ee) from home, inside the CDMP limits. The board is a
thin box placed at the final pose of the upper-arm link by the project's one placement rule (see
``reaching_board``; the Rust core's ``cdmp::tasks::reach::place_board`` applies the same rule to its
capsule model), pushed in until the link penetrates it by ``penetration`` (1.37 cm, the paper's
value without coupling).

Ball drop (Fig. 4c-d): start posture = IK for x0 = (0.312, 0.190, 0.790) m from home; the cup at
(0.318, 0.113, 0.670) m (centre of its floor's top face); a horizontal board above the start of the
hand path, its vertical edge between the start (y = 0.190) and the cup (y = 0.113), so the hand
starts under the board and must leave it sideways (the piecewise field of Eq. 30-31).
"""

from __future__ import annotations

import argparse
import math
import tomllib

import numpy as np

from .config import ObstacleSpec, load_robot, repo_root
from .plant import Plant
from .scene import Scene

# the reaching goal is defined once, in [reaching] goal_ee of config/scenes.toml
REACH_GOAL = tuple(tomllib.loads((repo_root() / "config" / "scenes.toml").read_text())["reaching"]["goal_ee"])
BALL_X0 = (0.312, 0.190, 0.790)
CUP = (0.318, 0.113, 0.670)


def quat_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = float(np.trace(r))
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = (v[0], v[1], v[2], (r[k, j] - r[j, k]) / s)
    n = math.sqrt(sum(c * c for c in q))
    return tuple(float(c / n) for c in q)  # type: ignore[return-value]


def reaching_board(plant: Plant, scene: Scene, q_goal: np.ndarray, link: str = "l_upper_arm",
                   penetration: float = 0.0137, size: tuple[float, float, float] = (0.12, 0.12, 0.01),
                   segment: tuple[str, str] = ("l_shoulder_3", "l_elbow_1")) -> ObstacleSpec:
    """The reaching board by the project's one placement rule (the Rust core's
    `cdmp::tasks::reach::place_board`), with pybullet's convex hull of `link` as the link geometry:

    1. the upper arm's axis runs between the frame origins of `segment` at `q_goal`; its middle
       `mid`, and `mid_home` at home;
    2. the board normal (from the board towards the arm) is the part of `mid_home - mid`
       perpendicular to the axis: the arm moves into the board and collides at the end;
    3. the board frame has z along the normal and x along the axis; `size` full extents
       (12 x 12 x 1 cm), centred on the normal through `mid`;
    4. it is moved along the normal until the link geometry penetrates it by `penetration`.
    """
    a_i, b_i = (plant.link_index[n] for n in segment)
    a, b = plant.fk(q_goal, a_i)[0], plant.fk(q_goal, b_i)[0]
    ah, bh = plant.fk(plant.home, a_i)[0], plant.fk(plant.home, b_i)[0]
    axis = (b - a) / np.linalg.norm(b - a)
    mid, mid_home = 0.5 * (a + b), 0.5 * (ah + bh)
    back = mid_home - mid
    back_perp = back - axis * float(axis @ back)
    if np.linalg.norm(back_perp) > 1e-6:
        n = back_perp / np.linalg.norm(back_perp)
    else:
        n = np.cross(axis, [0.0, 0.0, 1.0])
        n /= np.linalg.norm(n)
    y = np.cross(n, axis)
    quat = quat_from_matrix(np.column_stack([axis, y, n]))
    plant.reset(q_goal)
    centre = mid - n * 0.05
    for _ in range(6):
        spec = ObstacleSpec("reaching/board", "box", tuple(float(v) for v in size), tuple(centre.tolist()),  # type: ignore[arg-type]
                            quat, (0.2, 0.6, 0.9, 0.6))
        scene.add_obstacle(spec)
        d = scene.link_distances([link], 2.0)[0]
        centre = centre + n * (d.distance + penetration)
    scene.delete_obstacle(spec.id)
    return ObstacleSpec(spec.id, spec.shape, spec.size, tuple(centre.tolist()), quat, spec.color)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(repo_root() / "config" / "robot.toml"))
    a = ap.parse_args(argv)
    cfg = load_robot(a.config)
    plant = Plant(cfg)
    scene = Scene(plant)
    act = list(cfg.active_joints)

    def fmt(v: np.ndarray | tuple[float, ...]) -> str:
        return "[" + ", ".join(f"{float(x):.4f}" for x in v) + "]"

    qg, err = plant.ik(REACH_GOAL)
    assert err < 1e-4, err
    board = reaching_board(plant, scene, qg)
    scene.add_obstacle(board)
    plant.reset(qg)
    dists = {d.link_name: d.distance for d in scene.link_distances(cfg.monitored_links, 2.0)}
    print("# --- generated by python -m sim_bridge.scenegen ---")
    print("[reaching]")
    print(f"goal_ee = {fmt(REACH_GOAL)}")
    print("# IK solution for goal_ee from home (inside the CDMP limits):")
    print("goal = { " + ", ".join(f"{j} = {qg[plant.dof_of[j]]:.4f}" for j in act) + " }")
    print("# link-board distances at the goal posture [m]: " + ", ".join(f"{k} {v:+.4f}" for k, v in dists.items()))
    print("[reaching.start]  # home")
    print("[[reaching.obstacles]]")
    print(f'id = "{board.id}"\nshape = "box"\nsize = {fmt(board.size)}\nposition = {fmt(board.position)}')
    print(f"orientation = [{', '.join(f'{x:.6f}' for x in board.orientation)}]\ncolor = {fmt(board.color)}")
    scene.delete_all()

    qs, err = plant.ik(BALL_X0)
    assert err < 1e-4, err
    qc, err2 = plant.ik((CUP[0], CUP[1], CUP[2] + 0.075), qs)
    print("\n[ball_drop]")
    print(f"start_ee = {fmt(BALL_X0)}")
    print("[ball_drop.start]  # IK solution for start_ee from home")
    for j in act:
        print(f"{j} = {qs[plant.dof_of[j]]:.4f}")
    print("# IK solution 7.5 cm above the cup from the start (the held ball then just below the rim):")
    print("above_cup = { " + ", ".join(f"{j} = {qc[plant.dof_of[j]]:.4f}" for j in act) + " }")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
