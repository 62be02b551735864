#!/usr/bin/env python3
"""meshio reads boundary_surfaces.vtu of a run in a 3D region: triangle cells whose normals,
areas, faces and conditions close the boundary, and that are the triangles of the surface file.
Usage: meshio_surfaces.py OUT_DIR SURFACE_FILE FACE CONDITION

The region is the box minus the solid of SURFACE_FILE (read here by meshio, independently of
rsph): the outward normals of the region point into the solid, so the volume the triangles
enclose, (1/3) Σ area n·centroid, is minus the solid's. FACE and CONDITION are the expected
cell values."""

import sys

import warnings

import meshio
import numpy as np

# meshio probes an ASCII STL as binary first (an overflow warning it recovers from).
warnings.filterwarnings("ignore", category=RuntimeWarning)

out, surface, face, condition = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
m = meshio.read(f"{out}/boundary_surfaces.vtu")
tri = [c for c in m.cells if c.type == "triangle"]
assert len(tri) == 1 and len(m.cells) == 1, m.cells
t = tri[0].data
data = {k: v[0] for k, v in m.cell_data.items()}
for key in ("normal", "area", "face", "condition"):
    assert key in data, f"no cell array {key}: {list(data)}"
a, b, c = (m.points[t[:, k]] for k in range(3))
cross = np.cross(b - a, c - a)
area = 0.5 * np.linalg.norm(cross, axis=1)
assert np.allclose(area, data["area"], rtol=1e-14, atol=0), "areas"
n = data["normal"]
assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-14)
assert np.allclose(n, cross / (2 * area[:, None]), atol=1e-14), "normal along (b − a) × (c − a)"
closure = np.abs((area[:, None] * n).sum(0)).max()
assert closure < 1e-13, closure
enclosed = (area * (n * (a + b + c) / 3).sum(1)).sum() / 3
s = meshio.read(surface)
st = s.cells_dict["triangle"]
sa, sb, sc = (s.points[st[:, k]].astype(float) for k in range(3))
solid = abs(np.einsum("ij,ij->i", sa, np.cross(sb, sc)).sum() / 6)
assert len(t) == len(st), (len(t), len(st))
# rsph stores STL coordinates in single precision, as the binary format does (rounding of
# 6e-8 relative per coordinate); meshio keeps the ASCII digits: volumes agree to 3 × 6e-8.
assert abs(enclosed + solid) < 2e-7 * solid, (enclosed, solid)
assert (data["face"] == face).all() and (data["condition"] == condition).all()
print(f"boundary_surfaces.vtu: {len(t)} triangles, closed to {closure:.1e}, volume {-enclosed:.12f}")
