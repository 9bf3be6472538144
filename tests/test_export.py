"""ParaView files, snapshots, movies and energy plots from run files."""

import sys
import xml.etree.ElementTree as ET

import matplotlib

matplotlib.use("Agg")

import meshio
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from PIL import Image

import dfem._core as core
import dfem.export as export
from dfem.analysis.stress import von_mises_stress
from dfem.export import energy_figure, export_movie, export_vtk, snapshot_figure
from dfem.io import ModelInfo, RunWriter, open_run

LEG = 3.0e-3  # m
RADIUS = 4.0e-3  # m
N_FRAMES = 4


def bed_model(nx=8, ny=3, projectile=True):
    """nx * ny right triangles (one body each, own nodes) in a bin, and a 32-quad disk above them."""
    nodes, tris = [], []
    for i in range(nx):
        for j in range(ny):
            x, y = 1.25 * LEG * i + 2e-4, 1.25 * LEG * j
            tris.append([len(nodes), len(nodes) + 1, len(nodes) + 2])
            nodes += [[x, y], [x + LEG, y], [x, y + LEG]]
    t = len(tris)
    width, depth = nx * 1.25 * LEG + 2e-4, 0.02
    disk_nodes, disk_quads = core.disk_mesh((0.3 * width, ny * 1.25 * LEG + 1.5 * RADIUS), RADIUS)
    if not projectile:
        disk_nodes, disk_quads = np.zeros((0, 2)), np.zeros((0, 4), dtype=np.int64)
    quads = disk_quads + len(nodes)
    nodes = np.vstack([np.array(nodes), disk_nodes])
    nan = np.full((3, 4, 2), np.nan)
    extra = [1] if projectile else []
    return ModelInfo(
        nodes0=nodes, triangles=tris, quads=quads, triangle_body=np.arange(t), quad_body=np.full(len(quads), t),
        body_material=[0] * t + extra, body_role=[0] * t + extra,
        materials=[[2600.0, 7.0e9, 0.2], [2500.0, 4.5e9, 0.2]],
        obstacle_names=["floor", "left_wall", "right_wall"], obstacle_vertices=nan,
        obstacle_normal=[[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]], obstacle_point=[[0.0, 0.0], [0.0, 0.0], [width, 0.0]],
        thickness=1.0, bin_width=width, bin_depth=depth, projectile_body=t if projectile else -1,
        projectile_radius=RADIUS if projectile else float("nan"),
    )


def write_synthetic(path, stress=True, track=True):
    """A run whose disk moves right and down by 1 mm per frame; grains jiggle randomly."""
    m = bed_model()
    rng = np.random.default_rng(0)
    proj = m.projectile_nodes
    with RunWriter(path, "impact", "", m, seed=0, stress=stress, strain=stress) as w:
        for k in range(N_FRAMES):
            pos = m.nodes0 + rng.normal(0, 2e-5, m.nodes0.shape) * (k > 0)
            pos[proj] += k * np.array([1e-3, -1e-3])
            vel = rng.normal(0, 0.1, m.nodes0.shape)
            vel[proj] = [1.0, -1.0]
            extra = {}
            if stress:
                extra = dict(stress=rng.normal(0, 1e5, (m.n_elements, 4)) * (k + 1),
                             strain=rng.normal(0, 1e-5, (m.n_elements, 4)))
            w.write_frame(k * 1e-3, 100 * k, pos, vel, **extra)
        if track:
            t = np.linspace(0, (N_FRAMES - 1) * 1e-3, 31)
            start = m.nodes0[proj].mean(axis=0)
            w.append_track({"time": t, "position": start + np.outer(t / 1e-3, [1e-3, -1e-3]),
                            "velocity": np.tile([1.0, -1.0], (31, 1)), "spin": np.zeros(31),
                            "in_contact": t > 1e-3, "contact_force": np.zeros((31, 2))})
        h = {"step": np.arange(0, 301, 10), "time": np.arange(0, 301, 10) * 1e-5}
        for name in core.ENERGY_NAMES:
            h[name] = np.zeros(31)
        h["kinetic"] = 1.0 - 0.1 * h["time"] / 3e-3
        h["friction_dissipation"] = 0.1 * h["time"] / 3e-3
        h["balance_relative"] = 1e-4 * np.sin(h["time"] / 3e-4)
        w.append_energies(h)
        w.set_status("complete", "duration reached")
    return path


@pytest.fixture
def run_path(tmp_path):
    return write_synthetic(tmp_path / "run.h5")


# ---------------------------------------------------------------------------- ParaView


def test_vtk_files_readable_by_meshio(run_path, tmp_path):
    pvd = export_vtk(run_path, tmp_path / "vtk")
    assert pvd == tmp_path / "vtk" / "run.pvd"
    with open_run(run_path) as run:
        m = run.model
        t, q = len(m.triangles), len(m.quads)
        for i in range(N_FRAMES):
            fr = run.frame(i)
            mesh = meshio.read(tmp_path / "vtk" / f"frame_{i:05d}.vtu")
            assert [(c.type, len(c.data)) for c in mesh.cells] == [("triangle", t), ("quad", q)]
            np.testing.assert_array_equal(mesh.cells[0].data, m.triangles)
            np.testing.assert_array_equal(mesh.cells[1].data, m.quads)
            np.testing.assert_allclose(mesh.points[:, :2], fr.positions)
            assert set(mesh.cell_data) == {"body", "material", "role", "stress", "von_mises_stress", "strain"}
            np.testing.assert_array_equal(np.concatenate(mesh.cell_data["body"]), m.element_body)
            np.testing.assert_array_equal(np.concatenate(mesh.cell_data["material"]), np.r_[np.zeros(t), np.ones(q)])
            np.testing.assert_array_equal(np.concatenate(mesh.cell_data["role"]), np.r_[np.zeros(t), np.ones(q)])
            stress = np.concatenate(mesh.cell_data["stress"])
            assert stress.shape == (t + q, 4)
            np.testing.assert_allclose(stress, fr.stress)
            np.testing.assert_allclose(np.concatenate(mesh.cell_data["von_mises_stress"]), von_mises_stress(fr.stress))
            np.testing.assert_allclose(np.concatenate(mesh.cell_data["strain"]), fr.strain)
            vel = mesh.point_data["velocity"]
            assert vel.shape == (m.n_nodes, 3) and not vel[:, 2].any()
            np.testing.assert_allclose(vel[:, :2], fr.velocities)
            np.testing.assert_allclose(mesh.point_data["displacement"][:, :2], fr.positions - run.frame(0).positions)
    root = ET.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    sets = root.findall("./Collection/DataSet")
    assert [d.get("file") for d in sets] == [f"frame_{i:05d}.vtu" for i in range(N_FRAMES)]
    np.testing.assert_array_equal([float(d.get("timestep")) for d in sets], np.arange(N_FRAMES) * 1e-3)


def test_vtk_subset_and_without_stress(tmp_path):
    path = write_synthetic(tmp_path / "plain.h5", stress=False)
    with open_run(path) as run:
        pvd = export_vtk(run, tmp_path / "vtk", frames=[0, -1])
    files = sorted(p.name for p in (tmp_path / "vtk").glob("*.vtu"))
    assert files == ["frame_00000.vtu", f"frame_{N_FRAMES - 1:05d}.vtu"]
    assert len(ET.parse(pvd).getroot().findall("./Collection/DataSet")) == 2
    mesh = meshio.read(tmp_path / "vtk" / files[0])
    assert set(mesh.cell_data) == {"body", "material", "role"}
    assert set(mesh.point_data) == {"velocity", "displacement"}
    assert not mesh.point_data["displacement"].any()


# ---------------------------------------------------------------------------- figures


def _labels(fig):
    return [ax.get_ylabel() for ax in fig.axes] + [ax.get_xlabel() for ax in fig.axes]


def test_snapshot_has_grains_projectile_path_walls_and_colourbar(run_path):
    with open_run(run_path) as run:
        fig = snapshot_figure(run, frame=-1)
        m = run.model
        ax = fig.axes[0]
        grains = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(grains) == 1 and len(grains[0].get_paths()) == m.n_grains
        speed = np.linalg.norm(run.frame(-1).velocities[m.triangles], axis=-1).mean(axis=1)
        np.testing.assert_allclose(grains[0].get_array(), speed)
        path = [line for line in ax.lines if line.get_label() == "projectile path"]
        assert len(path) == 1
        x, y = path[0].get_data()
        assert len(x) == 31  # every track sample up to the last frame
        walls = {line.get_gid() for line in ax.lines} - {None}
        assert walls == {"obstacle:floor", "obstacle:left_wall", "obstacle:right_wall"}
        outline = [p for p in ax.patches if p.get_label() == "projectile"]
        assert len(outline) == 1 and len(outline[0].get_xy()) >= 16  # closed loop round the 32-quad disk
        centre = outline[0].get_xy()[:-1].mean(axis=0)
        np.testing.assert_allclose(centre, run.frame(-1).positions[m.projectile_nodes].mean(axis=0), atol=1e-4)
        assert "mean node speed (m/s)" in _labels(fig)
        assert ax.get_aspect() == 1.0
        assert "t = 3.000 ms" in ax.get_title()


def test_snapshot_fields_and_path_without_track(tmp_path):
    path = write_synthetic(tmp_path / "notrack.h5", track=False)
    with open_run(path) as run:
        fig = snapshot_figure(run, frame=2, field="von_mises", xlim=(0.0, 0.02), ylim=(-0.001, 0.015))
        ax = fig.axes[0]
        assert ax.get_xlim() == (0.0, 0.02)
        grains = ax.collections[0]
        g = run.model.grain_elements
        np.testing.assert_allclose(grains.get_array(), np.maximum(von_mises_stress(run.frame(2).stress[g]) / 7e9,
                                                                  grains.norm.vmin))
        assert type(grains.norm).__name__ == "LogNorm"
        assert any("von Mises" in s for s in _labels(fig))
        (trail,) = [line for line in ax.lines if line.get_label() == "projectile path"]
        x, y = trail.get_data()  # node centroids of frames 0..2
        assert len(x) == 3 and np.allclose(np.diff(x), 1e-3, atol=3e-5) and np.allclose(np.diff(y), -1e-3, atol=3e-5)

        fig = snapshot_figure(run, frame=1, field="displacement")
        assert "mean node displacement from frame 0 (m)" in _labels(fig)
        assert fig.axes[0].collections[0].get_array().max() > 0
        fig = snapshot_figure(run, frame=0, field="body")
        np.testing.assert_array_equal(fig.axes[0].collections[0].get_array(), np.arange(run.model.n_grains))
        with pytest.raises(ValueError, match="field"):
            snapshot_figure(run, field="temperature")


def test_von_mises_needs_stress(tmp_path):
    path = write_synthetic(tmp_path / "plain.h5", stress=False)
    with pytest.raises(ValueError, match="stress"):
        snapshot_figure(path, field="von_mises")


def test_snapshot_into_given_axes(run_path):
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot(1, 2, 2)
    assert snapshot_figure(run_path, frame=0, ax=ax) is fig
    assert len(ax.collections) == 1 and len(fig.axes) == 2  # the axes and its colourbar


def test_snapshot_of_a_bed_without_projectile(tmp_path):
    m = bed_model(projectile=False)
    rng = np.random.default_rng(1)
    with RunWriter(tmp_path / "bed.h5", "bed", "", m, seed=0) as w:
        for k in range(2):
            w.write_frame(k * 0.01, k, m.nodes0, rng.normal(size=m.nodes0.shape))
    fig = snapshot_figure(tmp_path / "bed.h5")
    ax = fig.axes[0]
    assert len(ax.collections[0].get_paths()) == m.n_grains
    assert not [p for p in ax.patches if p.get_label() == "projectile"]
    assert not [line for line in ax.lines if line.get_label() == "projectile path"]
    export_vtk(tmp_path / "bed.h5", tmp_path / "vtk")
    mesh = meshio.read(tmp_path / "vtk" / "frame_00001.vtu")
    assert [c.type for c in mesh.cells] == ["triangle"]


def test_energy_figure(run_path):
    fig = energy_figure(run_path)
    top, bottom = fig.axes
    assert {line.get_label() for line in top.lines} == {"kinetic", "friction dissipation"}  # zero terms left out
    assert bottom.get_ylabel() == "relative balance error (-)" and bottom.get_xlabel() == "time (s)"
    assert len(bottom.lines[0].get_xdata()) == 31
    assert top.get_ylabel().startswith("energy (J")


def test_energy_figure_without_energies(tmp_path):
    m = bed_model()
    with RunWriter(tmp_path / "bed.h5", "bed", "", m, seed=0) as w:
        w.write_frame(0.0, 0, m.nodes0, np.zeros_like(m.nodes0))
    with pytest.raises(ValueError, match="energy"):
        energy_figure(tmp_path / "bed.h5")


# ---------------------------------------------------------------------------- movies


def test_a_movie_is_an_mp4_from_the_imageio_ffmpeg_wheel_with_every_frame(run_path, tmp_path):
    # No system ffmpeg needed: the wheel's executable writes it; read back, it holds every frame.
    import imageio_ffmpeg

    assert export._ffmpeg_path() == imageio_ffmpeg.get_ffmpeg_exe()
    out = export_movie(run_path, tmp_path / "movie.mp4", fps=10, dpi=40)
    assert out == tmp_path / "movie.mp4" and out.stat().st_size > 0
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n_frames == N_FRAMES and seconds == pytest.approx(N_FRAMES / 10, abs=0.051)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = reader.__next__()
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    assert len(frames) == N_FRAMES and w % 2 == 0 and h % 2 == 0
    assert (frames[0] != frames[-1]).any()  # the frames differ: the disk moved
    # A path without a suffix becomes an MP4.
    assert export_movie(run_path, tmp_path / "plain", dpi=30, frames=[0]) == tmp_path / "plain.mp4"


def test_a_gif_asked_for_is_a_gif(run_path, tmp_path):
    out = export_movie(run_path, tmp_path / "movie.gif", fps=10, dpi=40)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == N_FRAMES
        assert gif.info["duration"] == 100 and gif.info["loop"] == 0


def test_gif_requested_explicitly_with_frames_and_field(run_path, tmp_path, monkeypatch):
    monkeypatch.setattr(export, "_ffmpeg_path", lambda: pytest.fail("ffmpeg must not be looked up for .gif"))
    out = export_movie(run_path, tmp_path / "sub" / "stress.gif", field="von_mises", frames=[1, 3], dpi=30)
    with Image.open(out) as gif:
        assert gif.n_frames == 2


FAKE_FFMPEG = """#!{python}
import sys
args = sys.argv[1:]
w, h = map(int, args[args.index("-s") + 1].split("x"))
data = sys.stdin.buffer.read()
with open(args[-1], "w") as out:
    out.write(f"{{len(data) // (w * h * 4)}} {{len(data) % (w * h * 4)}} {{args[args.index('-r') + 1]}}")
"""


def test_movie_pipes_raw_frames_to_ffmpeg(run_path, tmp_path, monkeypatch):
    """The MP4 path with a stand-in ffmpeg that counts the raw RGBA frames it receives."""
    exe = tmp_path / "ffmpeg"
    exe.write_text(FAKE_FFMPEG.format(python=sys.executable))
    exe.chmod(0o755)
    monkeypatch.setattr(export, "_ffmpeg_path", lambda: str(exe))
    out = export_movie(run_path, tmp_path / "movie.mp4", fps=12, dpi=30, frames=[0, 1, 2])
    assert out == tmp_path / "movie.mp4"
    assert out.read_text() == "3 0 12"  # three whole frames, nothing left over, at 12 fps


def test_movie_reports_ffmpeg_failure(run_path, tmp_path, monkeypatch):
    exe = tmp_path / "ffmpeg"
    exe.write_text(f"#!{sys.executable}\nimport sys\nsys.stdin.buffer.read()\nsys.stderr.write('no libx264')\n"
                   "sys.exit(1)\n")
    exe.chmod(0o755)
    monkeypatch.setattr(export, "_ffmpeg_path", lambda: str(exe))
    with pytest.raises(RuntimeError, match="no libx264"):
        export_movie(run_path, tmp_path / "movie.mp4", dpi=30, frames=[0])
    exe.write_text(f"#!{sys.executable}\nimport sys\nsys.stderr.write('Unknown encoder')\nsys.exit(1)\n")
    with pytest.raises(RuntimeError, match="Unknown encoder"):  # exits before reading its input
        export_movie(run_path, tmp_path / "movie.mp4", dpi=30)
