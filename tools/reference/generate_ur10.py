"""Regenerates tools/reference/fixtures/ur10.json, which holds reachcast's UR10 forward kinematics
(ur/src/kinematics.rs) to numpy and scipy: the flange pose of 200 joint vectors, by the standard
Denavit-Hartenberg chain in numpy and the rotation vector from scipy's `Rotation.as_rotvec`.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/generate_ur10.py
"""

import json
import pathlib

import numpy as np
from scipy.spatial.transform import Rotation

OUT = pathlib.Path(__file__).parent / "fixtures" / "ur10.json"

# Universal Robots' published UR10 parameters: d, a (m), alpha (rad) for joints 1-6.
D = [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922]
A = [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0]
ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh(theta, d, a, alpha):
    """Rz(theta) Tz(d) Tx(a) Rx(alpha) as one homogeneous matrix."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def flange(q):
    t = np.eye(4)
    for theta, d, a, alpha in zip(q, D, A, ALPHA):
        t = t @ dh(theta, d, a, alpha)
    return t


def main():
    rng = np.random.default_rng(20261214)
    joints = [np.zeros(6), np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])]
    joints += list(rng.uniform(-2 * np.pi, 2 * np.pi, size=(198, 6)))
    cases = []
    for q in joints:
        t = flange(q)
        cases.append(
            {
                "q": q.tolist(),
                "position": t[:3, 3].tolist(),
                "rotation": Rotation.from_matrix(t[:3, :3]).as_rotvec().tolist(),
            }
        )
    OUT.write_text(json.dumps({"cases": cases}, indent=1) + "\n")
    print(f"wrote {OUT} ({len(cases)} cases)")


if __name__ == "__main__":
    main()
