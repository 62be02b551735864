#!/usr/bin/env python3
"""Reads the frames of a distributed run (one .vtu piece per rank, listed in a .pvtu index per
frame, the indices listed in frames.pvd) with meshio, and compares them with the frames of the
serial run of the same configuration: the same times, the pieces together hold every particle
id exactly once, and every point-data array and position is bitwise the serial one.

Usage: python3 tests/meshio_pieces.py SERIAL_DIR DISTRIBUTED_DIR RANKS
"""

import os
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np


def fail(message):
    print(f"meshio_pieces: FAIL: {message}", file=sys.stderr)
    sys.exit(1)


def frames(out):
    return [
        (float(ds.get("timestep")), ds.get("file"))
        for ds in ET.parse(f"{out}/frames.pvd").getroot().findall(".//DataSet")
    ]


def read_pieces(out, index, ranks):
    root = ET.parse(f"{out}/{index}").getroot()
    if root.get("type") != "PUnstructuredGrid":
        fail(f"{index}: type {root.get('type')}")
    sources = [p.get("Source") for p in root.iter("Piece")]
    if len(sources) != ranks:
        fail(f"{index}: {len(sources)} pieces for {ranks} ranks")
    declared = {a.get("Name") for a in root.find(".//PPointData")}
    meshes = [meshio.read(os.path.join(out, s)) for s in sources]
    for s, m in zip(sources, meshes):
        if set(m.point_data) != declared:
            fail(f"{s}: arrays {sorted(m.point_data)}, the index declares {sorted(declared)}")
    points = np.concatenate([m.points for m in meshes])
    data = {
        name: np.concatenate([np.asarray(m.point_data[name]) for m in meshes])
        for name in declared
    }
    return points, data


def main():
    serial, distributed, ranks = sys.argv[1], sys.argv[2], int(sys.argv[3])
    a, b = frames(serial), frames(distributed)
    if [t for t, _ in a] != [t for t, _ in b]:
        fail(f"frame times differ: {a} against {b}")
    for (t, fa), (_, fb) in zip(a, b):
        mesh = meshio.read(f"{serial}/{fa}")
        points, data = read_pieces(distributed, fb, ranks)
        ids = np.ravel(data["id"]).astype(np.int64)
        n = len(mesh.points)
        if sorted(ids.tolist()) != list(range(n)):
            fail(f"{fb}: the pieces do not hold every particle id once")
        order = np.argsort(ids)
        if not np.array_equal(points[order], mesh.points):
            fail(f"{fb}: positions differ from {fa}")
        for name, values in mesh.point_data.items():
            if name not in data:
                fail(f"{fb}: no array {name}")
            if not np.array_equal(np.asarray(data[name])[order], np.asarray(values)):
                fail(f"{fb}: array {name} differs from {fa}")
    print(f"meshio_pieces: {len(a)} frames of {ranks} pieces equal the serial frames")


main()
