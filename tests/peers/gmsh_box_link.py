"""Peer mesh for native/tests/gmsh_peer.rs: a solid box link meshed by Gmsh (PyPI `gmsh`).

Usage: gmsh_box_link.py OUT.msh L W H NX NY NZ
Writes an MSH 4.1 ASCII file in millimetres: the box [0, L] x [-W/2, W/2] x [-H/2, H/2] (given in
mm), a transfinite (structured) hexahedral mesh of NX x NY x NZ elements, physical surfaces "A"
(x = 0) and "B" (x = L) and the physical volume "body". Prints the Gmsh version.
"""
import sys

import gmsh


def main():
    out = sys.argv[1]
    length, width, height = (float(v) for v in sys.argv[2:5])
    nx, ny, nz = (int(v) for v in sys.argv[5:8])
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("box_link")
    vol = gmsh.model.occ.addBox(0.0, -width / 2, -height / 2, length, width, height)
    gmsh.model.occ.synchronize()
    eps = 1e-6 * length
    for _, curve in gmsh.model.getEntities(1):
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(1, curve)
        span = [x1 - x0, y1 - y0, z1 - z0]
        n = [nx, ny, nz][max(range(3), key=lambda k: span[k])]
        gmsh.model.mesh.setTransfiniteCurve(curve, n + 1)
    faces = {}
    for _, surf in gmsh.model.getEntities(2):
        gmsh.model.mesh.setTransfiniteSurface(surf)
        gmsh.model.mesh.setRecombine(2, surf)
        x0, _, _, x1, _, _ = gmsh.model.getBoundingBox(2, surf)
        if abs(x1 - x0) < eps:
            faces["A" if abs(x0) < eps else "B"] = surf
    gmsh.model.mesh.setTransfiniteVolume(vol)
    gmsh.model.addPhysicalGroup(2, [faces["A"]], name="A")
    gmsh.model.addPhysicalGroup(2, [faces["B"]], name="B")
    gmsh.model.addPhysicalGroup(3, [vol], name="body")
    gmsh.model.mesh.generate(3)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 0)
    gmsh.write(out)
    print(gmsh.option.getString("General.Version"))
    gmsh.finalize()


if __name__ == "__main__":
    main()
