#!/usr/bin/env python3
"""Particle and carpet files read back through VTK's own reader: the binary files (the
default) hold the same arrays as the ASCII ones (output.vtk_format = "ascii"), and both
carry the terrain's coordinate system and origin: every particle, put on the map with
the files' field data, lies on terrain.tif (read through gdalinfo), in the same
coordinate system. Usage: vtk_georef_test.py RIVULET_BINARY"""
import glob
import json
import os
import subprocess
import sys
import tempfile

import vtk


def field(data, name):
    a = data.GetFieldData().GetAbstractArray(name)
    if a is None:
        sys.exit(f"FAIL: no field data array {name}")
    if isinstance(a, vtk.vtkStringArray):
        return a.GetValue(0)
    return [a.GetValue(k) for k in range(a.GetNumberOfValues())]


def read(f):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(f)
    r.Update()
    return r.GetOutput()


def same_arrays(a_file, b_file):
    """The points and every point array of two files, equal to the ASCII files' 7 digits."""
    a, b = read(a_file), read(b_file)
    if a.GetNumberOfPoints() != b.GetNumberOfPoints() or a.GetNumberOfPoints() == 0:
        sys.exit(f"FAIL: {a_file} and {b_file}: {a.GetNumberOfPoints()} and {b.GetNumberOfPoints()} points")
    if a.GetNumberOfCells() != b.GetNumberOfCells():
        sys.exit(f"FAIL: {a_file} and {b_file}: {a.GetNumberOfCells()} and {b.GetNumberOfCells()} cells")
    pairs = [("points", a.GetPoints().GetData(), b.GetPoints().GetData())]
    pa, pb = a.GetPointData(), b.GetPointData()
    if pa.GetNumberOfArrays() != pb.GetNumberOfArrays() or pa.GetNumberOfArrays() == 0:
        sys.exit(f"FAIL: {a_file}: {pa.GetNumberOfArrays()} point arrays, {b_file}: {pb.GetNumberOfArrays()}")
    for i in range(pa.GetNumberOfArrays()):
        name = pa.GetArrayName(i)
        pairs.append((name, pa.GetArray(name), pb.GetArray(name)))
    for name, x, y in pairs:
        if y is None or x.GetNumberOfValues() != y.GetNumberOfValues():
            sys.exit(f"FAIL: {b_file}: array {name} missing or of another length")
        for k in range(0, x.GetNumberOfValues(), max(1, x.GetNumberOfValues() // 2000)):
            u, v = x.GetValue(k), y.GetValue(k)
            if abs(u - v) > 1e-6 * max(1.0, abs(u)):
                sys.exit(f"FAIL: {name}[{k}]: {u} in {a_file}, {v} in {b_file}")
    return len(pairs)


def main():
    binary = sys.argv[1]
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "run")
        args = ["run", "flood", "--steps", "10", "-q", "--set", "output.render=false", "--set", "output.carpet=vtp",
                "--set", "output.interval=0"]
        subprocess.run([binary] + args + ["--out", out], check=True, stdout=subprocess.DEVNULL)
        subprocess.run([binary] + args + ["--out", out + "_ascii", "--set", "output.vtk_format=\"ascii\""], check=True,
                       stdout=subprocess.DEVNULL)
        compared = 0
        for sub in ("particles", "carpet"):
            for f in sorted(glob.glob(os.path.join(out, sub, "*.vtp"))):
                text = open(f, "rb").read(4096)
                if b'format="appended"' not in text:
                    sys.exit(f"FAIL: {f} is not binary (appended)")
                compared += same_arrays(f.replace(out, out + "_ascii"), f)
        if compared < 8:
            sys.exit(f"FAIL: only {compared} arrays compared")
        info = json.loads(subprocess.run(["gdalinfo", "-json", os.path.join(out, "terrain.tif")], check=True,
                                         capture_output=True, text=True).stdout)
        gt = info["geoTransform"]
        w, h = info["size"]
        xs = sorted([gt[0], gt[0] + w * gt[1]])
        ys = sorted([gt[3], gt[3] + h * gt[5]])
        files = sorted(glob.glob(os.path.join(out, "particles", "*.vtp"))) + \
            sorted(glob.glob(os.path.join(out, "carpet", "*.vtp")))
        if len(files) < 2:
            sys.exit(f"FAIL: expected particle and carpet files, got {files}")
        for f in files:
            r = vtk.vtkXMLPolyDataReader()
            r.SetFileName(f)
            r.Update()
            data = r.GetOutput()
            n = data.GetNumberOfPoints()
            if n == 0:
                sys.exit(f"FAIL: {f}: no points")
            name, wkt = field(data, "crs_name"), field(data, "crs_wkt")
            if name != "WGS 84" or "4326" not in wkt:
                sys.exit(f"FAIL: {f}: crs_name {name!r}, wkt {wkt[:80]!r}; expected the terrain's WGS 84")
            if "WGS 84" not in info["coordinateSystem"]["wkt"]:
                sys.exit("FAIL: terrain.tif is not in WGS 84")
            ox, oy = field(data, "map_origin")
            sx, sy = field(data, "map_per_metre")
            pts = data.GetPoints()
            for k in range(0, n, max(1, n // 500)):
                x, y, _ = pts.GetPoint(k)
                mx, my = ox + sx * x, oy + sy * y
                if not (xs[0] <= mx <= xs[1] and ys[0] <= my <= ys[1]):
                    sys.exit(f"FAIL: {f}: point {k} at ({x}, {y}) m maps to ({mx}, {my}), off the terrain {xs} x {ys}")
        print(f"ok: {len(files)} files, georeferenced; {compared} arrays equal in binary and ASCII")


main()
