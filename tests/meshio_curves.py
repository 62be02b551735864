#!/usr/bin/env python3
"""meshio reads boundary_curves.vtu of a run in a region: line cells whose normals, lengths,
faces and conditions close the boundary. Usage: meshio_curves.py OUT_DIR AREA FACE CONDITION

AREA is the area the curves enclose, counted positive where the region is inside them (the
chords of a circle: 256 segments); FACE and CONDITION are the expected cell values."""

import sys

import meshio
import numpy as np

out, area, face, condition = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
m = meshio.read(f"{out}/boundary_curves.vtu")
lines = [c for c in m.cells if c.type == "line"]
assert len(lines) == 1 and len(m.cells) == 1, m.cells
seg = lines[0].data
data = {k: v[0] for k, v in m.cell_data.items()}
for key in ("normal", "length", "face", "condition"):
    assert key in data, f"no cell array {key}: {list(data)}"
a, b = m.points[seg[:, 0], :2], m.points[seg[:, 1], :2]
length = np.hypot(*(b - a).T)
assert np.allclose(length, data["length"], rtol=0, atol=1e-14)
n = data["normal"][:, :2]
assert np.allclose(np.hypot(*n.T), 1.0, atol=1e-14)
# The normal is the right normal of the segment's direction, and the curves close.
t = (b - a) / length[:, None]
assert np.allclose(n, np.stack([t[:, 1], -t[:, 0]], 1), atol=1e-14)
closure = np.abs((length[:, None] * n).sum(0)).max()
assert closure < 1e-13, closure
enclosed = 0.5 * (length * (n * 0.5 * (a + b)).sum(1)).sum()
assert abs(enclosed - area) < 1e-12, (enclosed, area)
assert (data["face"] == face).all() and (data["condition"] == condition).all()
print(f"boundary_curves.vtu: {len(seg)} segments, closed to {closure:.1e}, area {enclosed:.12f}")
