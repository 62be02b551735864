#!/usr/bin/env python3
"""Check that meshio reads an rsph .vtu file with the expected point arrays.

Usage:
    python3 meshio_check.py FILE.vtu [--points N] NAME[:COMPONENTS] ...

Each NAME must be a point-data array with one row per point; with :COMPONENTS (> 1) its shape
must be (points, COMPONENTS), otherwise (points,) or (points, 1). --points checks the number of
points. Every point must be covered by exactly one vertex cell. Exits with status 1 and a message
on the first failed check, 0 (printing a one-line summary) when all pass.

Requires meshio (pip install meshio).
"""

import argparse
import sys


def fail(message):
    print(f"meshio_check: FAIL: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--points", type=int, default=None, help="expected number of points")
    parser.add_argument("arrays", nargs="*", help="NAME or NAME:COMPONENTS")
    args = parser.parse_intermixed_args()

    import meshio
    import numpy as np

    try:
        mesh = meshio.read(args.file)
    except Exception as exc:  # any reader failure is a failed check
        fail(f"{args.file}: meshio cannot read it: {exc!r}")

    n = mesh.points.shape[0]
    if mesh.points.ndim != 2 or mesh.points.shape[1] != 3:
        fail(f"{args.file}: points have shape {mesh.points.shape}, expected ({n}, 3)")
    if args.points is not None and n != args.points:
        fail(f"{args.file}: {n} points, expected {args.points}")
    if not np.all(np.isfinite(mesh.points)):
        fail(f"{args.file}: non-finite point coordinates")

    vertices = [block for block in mesh.cells if block.type == "vertex"]
    others = [block.type for block in mesh.cells if block.type != "vertex"]
    if others:
        fail(f"{args.file}: unexpected cell types {others}")
    covered = np.sort(np.concatenate([b.data.ravel() for b in vertices])) if vertices else []
    if len(covered) != n or not np.array_equal(covered, np.arange(n)):
        fail(f"{args.file}: vertex cells do not cover each of the {n} points exactly once")

    for spec in args.arrays:
        name, _, comps = spec.rpartition(":") if ":" in spec else (spec, "", "1")
        try:
            comps = int(comps)
        except ValueError:
            fail(f"bad array spec {spec!r} (expected NAME or NAME:COMPONENTS)")
        if name not in mesh.point_data:
            fail(f"{args.file}: point array {name!r} missing (has {sorted(mesh.point_data)})")
        shape = mesh.point_data[name].shape
        expected = [(n, comps)] if comps > 1 else [(n,), (n, 1)]
        if shape not in expected:
            fail(f"{args.file}: array {name!r} has shape {shape}, expected {expected[0]}")

    print(f"meshio_check: OK: {args.file}: {n} points, arrays {[a for a in args.arrays]}")


if __name__ == "__main__":
    main()
