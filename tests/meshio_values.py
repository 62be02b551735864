#!/usr/bin/env python3
"""Reads the frames of `rsph run examples/advection-1d.toml` with meshio and checks them against
values computed here: every frame has 200 vertex points with the arrays u, error_u, volume, id;
error_u = u - sin(2 pi (x - t)) at the frame's time (from frames.pvd); the volumes are 1/200; the
final L2 error matches summary.json.

Usage: python3 tests/meshio_values.py OUT_DIR
"""

import json
import math
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np


def fail(message):
    print(f"meshio_values: FAIL: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    out = sys.argv[1]
    frames = ET.parse(f"{out}/frames.pvd").getroot().findall(".//DataSet")
    if len(frames) != 5:
        fail(f"expected 5 frames (t = 0, 0.25, ..., 1), found {len(frames)}")
    for ds in frames:
        t = float(ds.get("timestep"))
        mesh = meshio.read(f"{out}/{ds.get('file')}")
        if mesh.points.shape != (200, 3):
            fail(f"{ds.get('file')}: points of shape {mesh.points.shape}")
        if sum(len(c.data) for c in mesh.cells if c.type == "vertex") != 200:
            fail(f"{ds.get('file')}: not one vertex cell per point")
        for name in ("u", "error_u", "volume", "id"):
            if name not in mesh.point_data:
                fail(f"{ds.get('file')}: no point array {name}")
        x = mesh.points[:, 0]
        u = np.ravel(mesh.point_data["u"])
        err = np.ravel(mesh.point_data["error_u"])
        exact = np.sin(2.0 * math.pi * (x - t))
        if np.max(np.abs(err - (u - exact))) > 1e-13:
            fail(f"t = {t}: error_u is not u - sin(2 pi (x - t))")
        if np.max(np.abs(np.ravel(mesh.point_data["volume"]) - 1.0 / 200.0)) > 1e-16:
            fail(f"t = {t}: volumes are not 1/200")
    summary = json.load(open(f"{out}/summary.json"))
    l2 = math.sqrt(np.sum(np.ravel(mesh.point_data["volume"]) * err**2))
    if abs(l2 - summary["l2_error"]) > 1e-12 * l2:
        fail(f"L2 error {l2} from the frame, {summary['l2_error']} in summary.json")
    print(f"meshio_values: ok, {len(frames)} frames, final L2 error {l2:.6e}")


if __name__ == "__main__":
    main()
