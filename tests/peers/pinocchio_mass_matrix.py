"""Peer check of robomach's rigid-link, spring-joint model with Pinocchio (PyPI `pin`).

Usage: python3 pinocchio_mass_matrix.py model.json
The JSON (written by native/tests/pinocchio_peer.rs) holds, per joint: the placement of the joint
frame in its parent at q = 0 (rotation matrix, translation [m]), the unit rotation axis in that frame,
the link's mass [kg], centre of mass [m] and inertia about the centre of mass [kg m^2] in the joint
frame; the payload (spindle + tool) in the flange frame with the flange placement in the last joint
frame; the joint stiffnesses [N m/rad] and a list of configurations q [rad].
Pinocchio builds the same chain joint by joint (JointModelRevoluteUnaligned), computes M(q) with its
CRBA, and the natural frequencies of (K = diag(k), M(q)) are computed here with numpy
(Cholesky of M, symmetric eigenvalues). Prints one JSON object: {"pinocchio": version,
"mass_matrices": [...], "frequencies_hz": [...]}.
"""

import json
import sys

import numpy as np
import pinocchio as pin


def main():
    with open(sys.argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    model = pin.Model()
    parent = 0
    for j in spec["joints"]:
        placement = pin.SE3(np.array(j["rotation"]), np.array(j["translation"]))
        jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(np.array(j["axis"])), placement, j["name"])
        model.appendBodyToJoint(jid, pin.Inertia(j["mass"], np.array(j["com"]), np.array(j["inertia"])), pin.SE3.Identity())
        parent = jid
    p = spec["payload"]
    flange = pin.SE3(np.array(p["flange_rotation"]), np.array(p["flange_translation"]))
    model.appendBodyToJoint(parent, pin.Inertia(p["mass"], np.array(p["com"]), np.array(p["inertia"])), flange)
    data = model.createData()
    k = np.diag(np.array(spec["stiffness"]))
    masses, freqs = [], []
    for q in spec["poses"]:
        m = pin.crba(model, data, np.array(q))
        m = np.triu(m) + np.triu(m, 1).T  # crba fills the upper triangle
        l_inv = np.linalg.inv(np.linalg.cholesky(m))
        lam = np.linalg.eigvalsh(l_inv @ k @ l_inv.T)
        masses.append(m.tolist())
        freqs.append((np.sqrt(lam) / (2.0 * np.pi)).tolist())
    print(json.dumps({"pinocchio": pin.__version__, "mass_matrices": masses, "frequencies_hz": freqs}))


if __name__ == "__main__":
    main()
