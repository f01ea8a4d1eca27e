#!/usr/bin/env python3
"""Checks that every #include in src/ and include/rivulet/ points down the layers of
docs/architecture.md: a file may include headers of its own layer or of a lower one.
Prints each include that points up and exits 1 if there is any; 0 otherwise.
Usage: scripts/check_layers.py [REPO_ROOT]"""
import os
import re
import sys

# Bottom to top. A folder of src/ and the public headers it implements share a layer.
LAYERS = [
    ("core", ["core"], ["core", "archive"]),
    ("terrain, neighbors", ["terrain", "neighbors"], ["terrain", "neighbors"]),
    ("model", ["model"], ["model", "scenario", "state"]),
    ("physics", ["physics"], ["neighborhood", "sph", "collide", "sources", "boundary"]),
    ("solvers, study", ["solvers", "study"], ["solver", "neighbor_study"]),
    ("sim, carpet, io", ["sim", "carpet", "io"],
     ["sim", "synthetic", "carpet", "splat_carpet", "marching_cubes", "scene", "io", "plot"]),
    ("flood, render, validate", ["flood", "render", "validate"], ["flood", "render", "validate"]),
    ("output", ["output"], ["sinks", "summary", "carpet_mesh"]),
    ("run", ["run"], ["run", "simulation", "rivulet"]),
]


def rank_of_src_folder(folder):
    for r, (_, folders, _) in enumerate(LAYERS):
        if folder in folders:
            return r
    return None


def rank_of_header(name):
    for r, (_, _, headers) in enumerate(LAYERS):
        if name in headers:
            return r
    return None


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
    inc = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
    bad, unknown = [], []
    files = []
    for base in ("src", os.path.join("include", "rivulet")):
        for d, _, names in os.walk(os.path.join(root, base)):
            files += [os.path.join(d, n) for n in names if n.endswith((".h", ".cpp"))]
    for path in sorted(files):
        rel = os.path.relpath(path, root)
        parts = rel.split(os.sep)
        if parts[0] == "src":
            me = rank_of_src_folder(parts[1])
        else:
            me = rank_of_header(os.path.splitext(parts[2])[0])
        if me is None:
            unknown.append(rel)
            continue
        # The umbrella header includes everything by design.
        if rel == os.path.join("include", "rivulet", "rivulet.h"):
            continue
        with open(path, encoding="utf-8") as f:
            for line_no, line in enumerate(f, 1):
                m = inc.match(line)
                if not m:
                    continue
                target = m.group(1)
                if target.startswith("rivulet/"):
                    r = rank_of_header(os.path.splitext(target[len("rivulet/"):])[0])
                else:
                    r = rank_of_src_folder(target.split("/")[0]) if "/" in target else me
                if r is None:
                    unknown.append(f"{rel}:{line_no}: {target}")
                elif r > me:
                    bad.append(f"{rel}:{line_no}: includes {target} ({LAYERS[r][0]}) from {LAYERS[me][0]}")
    for u in unknown:
        print(f"check_layers: no layer for {u}")
    for b in bad:
        print(f"check_layers: {b}")
    if bad or unknown:
        print(f"check_layers: {len(bad)} include(s) point up, {len(unknown)} file(s) without a layer")
        return 1
    print(f"check_layers: {len(files)} files, every include points down")
    return 0


if __name__ == "__main__":
    sys.exit(main())
