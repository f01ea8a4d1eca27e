"""The Python module: scenes load and step, keys are set as Python values, the particle
arrays are read-only NumPy views of the simulation's own memory (no copies) that hold
what the particle files hold, springs and wind change the water, runs write what the
command line writes, and the example plots a gauge. Run by ctest (python_module)."""
import os
import subprocess
import sys

import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import vtk_to_numpy

import rivulet

# The scene the C++ tests of the API use too: a level plane 20 m square, one spring.
with open(os.path.join(os.path.dirname(__file__), "..", "run", "simulation_plane.toml")) as _f:
    PLANE = _f.read()


def test_load_set_step_and_summary():
    sim = rivulet.Simulation.load("rock", ["sim.seed=4"])
    sim.set("sph.viscosity", 0.25)
    sim.set("sph.model", "paper")
    sim.step(20)
    assert sim.steps == 20
    assert sim.time == pytest.approx(20 * 0.004, rel=0.5)
    s = sim.summary()
    assert s["steps"] == 20 and s["seed"] == 4 and s["scene"] == "rock"
    assert s["particles"]["alive"] == sim.count
    assert "sph.viscosity" not in sim.scene_toml  # TOML tables, not dotted keys
    assert "viscosity = 0.25" in sim.scene_toml


def test_bad_keys_and_late_sets_are_refused():
    sim = rivulet.Simulation.from_toml(PLANE)
    with pytest.raises(rivulet.UserError, match="viscosty"):
        sim.set("sph.viscosty", 1.0)
    with pytest.raises(TypeError):
        sim.set("sph.viscosity", object())
    sim.step(1)
    with pytest.raises(rivulet.UserError, match="before the first step"):
        sim.set("sph.viscosity", 0.5)
    with pytest.raises(rivulet.UserError):
        rivulet.Simulation.load("no-such-scene")


def test_views_are_read_only_no_copy_and_match_the_particle_file(tmp_path):
    sim = rivulet.Simulation.from_toml(PLANE)
    sim.step(60)
    x, y, z = sim.positions
    x2, _, _ = sim.positions
    assert x.dtype == np.float32 and x.shape == (sim.count,) and sim.count > 20
    assert not x.flags.owndata and not x.flags.writeable
    assert x.__array_interface__["data"][0] == x2.__array_interface__["data"][0]  # the same memory twice
    with pytest.raises(ValueError):
        x[0] = 1.0
    vx, vy, vz = sim.velocities
    path = str(tmp_path / "p.vtp")
    sim.write_particles(path)
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    d = r.GetOutput()
    pts = vtk_to_numpy(d.GetPoints().GetData())
    np.testing.assert_array_equal(pts[:, 0], x)
    np.testing.assert_array_equal(pts[:, 2], z)
    np.testing.assert_array_equal(vtk_to_numpy(d.GetPointData().GetArray("velocity"))[:, 1], vy)
    np.testing.assert_array_equal(vtk_to_numpy(d.GetPointData().GetArray("density")), sim.densities)
    np.testing.assert_array_equal(vtk_to_numpy(d.GetPointData().GetArray("radius")), sim.radii)
    np.testing.assert_array_equal(vtk_to_numpy(d.GetPointData().GetArray("id")), sim.ids)
    assert sim.flags.dtype == np.uint8 and sim.radii.min() >= 0.1 - 1e-6


def test_springs_and_wind_change_the_water():
    sim = rivulet.Simulation.from_toml(PLANE)
    sim.step(20)
    k = sim.add_spring(15.0, 10.0, rate=200.0, radius=(0.1, 0.12))
    assert k == 1 and sim.springs == 2
    sim.step(40)
    x, _, _ = sim.positions
    assert np.count_nonzero(np.abs(x - 15.0) < 2.0) > 10
    sim.move_spring(1, 10.0, 3.0)
    with pytest.raises(rivulet.UserError):
        sim.move_spring(9, 1.0, 1.0)
    vy0 = float(np.mean(sim.velocities[1]))
    sim.set_wind(0.0, 5.0, 0.0, 2.0)
    sim.step(40)
    assert float(np.mean(sim.velocities[1])) > vy0 + 0.5


def test_run_writes_what_the_command_line_writes(tmp_path):
    sim = rivulet.Simulation.from_toml(PLANE)
    out = tmp_path / "run"
    s = sim.run(str(out), steps=30)
    assert s["steps"] == 30 and s["status"] == "ok"
    for f in ("summary.json", "scene.resolved.toml", "terrain.tif", "particles.pvd"):
        assert (out / f).exists(), f
    assert sim.steps == 0  # its own state untouched


def test_the_example_plots_a_gauge(tmp_path):
    example = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python", "gauge_plot.py")
    png = tmp_path / "g.png"
    p = subprocess.run([sys.executable, example, "--steps", "1700", "--out", str(tmp_path / "f"), "--png", str(png)],
                       capture_output=True, text=True, env=os.environ)
    assert p.returncode == 0, p.stderr
    assert "below the breach: first wet at" in p.stdout, p.stdout
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
