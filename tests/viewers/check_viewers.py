"""Open panflow's trajectories and maps in OVITO's and VTK's Python modules (issue 7).

usage: check_viewers.py DIR_XYZ DIR_VTK DIR_LAMMPS [DIR_BOX_XYZ DIR_BOX_LAMMPS DIR_BALL]
Each DIR is a run folder written with output.trajectory_format = xyz, vtk, lammps
(the first and second with run.field_snapshots and run.bottom_map on); the optional
three are the periodic box's trajectories (xyz, lammps) and the ball's (issue 15: every
scene writes trajectories). Fails unless every frame opens and every property is
recognised under its viewer's own name, and the box's frames carry its periodic cube.
"""
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import vtk
from vtk.util.numpy_support import vtk_to_numpy
from ovito.io import import_file

xyz_dir, vtk_dir, lammps_dir = map(Path, sys.argv[1:4])
other_scenes = list(map(Path, sys.argv[4:7]))
failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def final_states(d):
    """Positions and velocities of the run's final frame, from panflow's own file."""
    lines = (d / "final_state.xyz").read_text().splitlines()
    n = int(lines[0])
    return n, [list(map(float, l.split()[1:7])) for l in lines[2 : 2 + n]]


# OVITO: the extended XYZ trajectory and the LAMMPS dump, every column mapped by name.
for path, wanted in [
    (xyz_dir / "trajectory.xyz", ["Position", "Velocity", "Angular Velocity", "Radius", "Particle Identifier", "Particle Type"]),
    (lammps_dir / "trajectory.lammpstrj", ["Position", "Velocity", "Angular Velocity", "Radius", "Particle Identifier", "Particle Type"]),
]:
    pipeline = import_file(str(path))
    frames = pipeline.source.num_frames
    check(frames > 1, f"OVITO opens {path.name}: {frames} frames")
    data = pipeline.compute(frames - 1)
    names = list(data.particles.keys())
    missing = [w for w in wanted if w not in names]
    check(not missing, f"OVITO maps every column of {path.name} ({names}); missing {missing}")
    t = data.attributes.get("Time", data.attributes.get("Timestep"))
    check(t is not None, f"OVITO reads the time of {path.name}'s frames: {t}")
    n = data.particles.count
    check(n > 0 and all(r > 0 for r in data.particles["Radius"][:]), f"{n} particles with radii in {path.name}")

# The other scenes: the box's cube is OVITO's periodic simulation cell.
for d in other_scenes:
    path = d / ("trajectory.lammpstrj" if (d / "trajectory.lammpstrj").exists() else "trajectory.xyz")
    pipeline = import_file(str(path))
    frames = pipeline.source.num_frames
    data = pipeline.compute(frames - 1)
    summary = json.loads((d / "summary.json").read_text())
    check(frames == summary["trajectory_frames"] and frames > 1,
          f"OVITO opens the {summary['scene']} scene's {path.name}: {frames} frames")
    if summary["scene"] == "box":
        L = summary["box_length"]
        diag = [data.cell[k][k] for k in range(3)]
        check(tuple(data.cell.pbc) == (True, True, True) and all(abs(x - L) < 1e-9 * L for x in diag),
              f"{d.name}/{path.name}: periodic cell {diag}, pbc {tuple(data.cell.pbc)}, box {L}")
    check(data.particles.count == summary["n"], f"{d.name}: {data.particles.count} particles")

# VTK: the .pvd index, every .vtp frame, its point arrays; the maps as ImageData.
pvd = vtk_dir / "trajectory.pvd"
sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
check(len(sets) > 1, f"trajectory.pvd indexes {len(sets)} frames")
times = [float(s.get("timestep")) for s in sets]
check(times == sorted(times), "frame times increase")
for s in sets:
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(vtk_dir / s.get("file")))
    r.Update()
    out = r.GetOutput()
    pd = out.GetPointData()
    arrays = {pd.GetArrayName(k): pd.GetArray(k).GetNumberOfComponents() for k in range(pd.GetNumberOfArrays())}
    good = (
        out.GetNumberOfPoints() > 0
        and out.GetNumberOfVerts() == out.GetNumberOfPoints()
        and arrays == {"velocity": 3, "omega": 3, "radius": 1, "id": 1}
        and pd.GetVectors().GetName() == "velocity"
    )
    if not good or s is sets[-1]:
        check(good, f"VTK reads {s.get('file')}: {out.GetNumberOfPoints()} points, arrays {arrays}")
# The last frame is the final state: same numbers, to the last bit.
n, final = final_states(vtk_dir)
r = vtk.vtkXMLPolyDataReader()
r.SetFileName(str(vtk_dir / sets[-1].get("file")))
r.Update()
pts = vtk_to_numpy(r.GetOutput().GetPoints().GetData())
vel = vtk_to_numpy(r.GetOutput().GetPointData().GetArray("velocity"))
same = all(list(pts[k]) + list(vel[k]) == final[k] for k in range(n))
check(same, "the last VTK frame equals final_state.xyz bit for bit")

for d in (xyz_dir, vtk_dir):
    for name, array in [
        ("velocity_bottom_layer.vti", "velocity"),
        ("velocity_vertical_plane.vti", "velocity"),
        ("bottom_map.vti", "momentum_per_second"),
    ]:
        r = vtk.vtkXMLImageDataReader()
        r.SetFileName(str(d / name))
        r.Update()
        im = r.GetOutput()
        a = im.GetCellData().GetArray(array)
        ok = a is not None and im.GetNumberOfCells() == a.GetNumberOfTuples() > 0
        if ok:
            values = vtk_to_numpy(a)
            ok = bool((values != 0).any()) and all(math.isfinite(x) for x in values.flat)
        check(ok, f"VTK reads {d.name}/{name}: {im.GetDimensions()} points, array {array}")

# Back the other way: OVITO writes the first frame (t = 0, the pan's pose at the start;
# its file has no Time) as its own extended XYZ, at full precision, which run.sh then
# starts a panflow run from (init.file).
from ovito.io import export_file

pipeline = import_file(str(xyz_dir / "trajectory.xyz"))
export_file(
    pipeline,
    str(xyz_dir / "ovito_export.xyz"),
    "xyz",
    columns=["Position.X", "Position.Y", "Position.Z", "Velocity.X", "Velocity.Y", "Velocity.Z", "Radius"],
    frame=0,
    precision=17,
)
check((xyz_dir / "ovito_export.xyz").exists(), "OVITO exports a frame as extended XYZ")

if failures:
    sys.exit(f"{len(failures)} check(s) failed")
print("every trajectory and map opened with all properties recognised")
