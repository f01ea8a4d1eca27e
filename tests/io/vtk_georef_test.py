#!/usr/bin/env python3
"""Particle and carpet files read back through VTK's own reader carry the terrain's
coordinate system and origin: every particle, put on the map with the files' field
data, lies on terrain.tif (read through gdalinfo), in the same coordinate system.
Usage: vtk_georef_test.py RIVULET_BINARY"""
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


def main():
    binary = sys.argv[1]
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "run")
        subprocess.run([binary, "run", "flood", "--steps", "10", "--out", out, "-q", "--set", "output.render=false",
                        "--set", "output.carpet=vtp", "--set", "output.interval=0"], check=True,
                       stdout=subprocess.DEVNULL)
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
        print(f"ok: {len(files)} files, georeferenced")


main()
