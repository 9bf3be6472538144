"""Looking at a run: ParaView files (VTU per frame + PVD), snapshots, movies, energy plots.

Every function takes a ``Run`` (``dfem.io.open_run``) or the path of a run file.
Figures are ``matplotlib.figure.Figure`` objects on the Agg canvas (no pyplot,
no global state). Movies are drawn frame by frame and streamed to the encoder
(MP4 through the ffmpeg of the ``imageio-ffmpeg`` wheel, a dependency, so every
install writes MP4; a GIF by Pillow only when asked for by a ``.gif`` path), so
memory does not grow with the number of frames. SI units; y up.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import subprocess
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from .io import Run, open_run

log = logging.getLogger(__name__)

FIELDS = ("speed", "body", "von_mises", "displacement")
_LABELS = {
    "speed": "mean node speed (m/s)",
    "body": "body index",
    "von_mises": "von Mises stress / Young's modulus (-)",
    "displacement": "mean node displacement from frame 0 (m)",
}
_LOG_DECADES = 4  # colour range of the von Mises field: max / 10^4 .. max


@contextlib.contextmanager
def _opened(run):
    """``run`` itself if it is a Run, else the run file at that path (closed afterwards)."""
    if isinstance(run, Run):
        yield run
    else:
        r = open_run(run)
        try:
            yield r
        finally:
            r.close()


def _frame_indices(run, frames):
    """Frame indices (non-negative) to export: all frames, or the given ones (negative allowed)."""
    n = run.n_frames
    if frames is None:
        idx = list(range(n))
    else:
        idx = [int(i) + n if int(i) < 0 else int(i) for i in np.atleast_1d(frames)]
        bad = [i for i in idx if not 0 <= i < n]
        if bad:
            raise IndexError(f"frames {bad} out of range: {run.path} has {n} frames")
    if not idx:
        raise ValueError(f"{run.path}: no frames to export")
    return idx


def _von_mises(stress):
    from .analysis.stress import von_mises_stress  # the one definition of sigma_vM

    return von_mises_stress(stress)


# --------------------------------------------------------------------------- ParaView


def export_vtk(run, out_dir, frames=None) -> Path:
    """Write one VTU file per frame (``frame_00000.vtu``…, numbered by frame index) and ``run.pvd``.

    Cells: blocks "triangle" and "quad". Cell data: ``body``, ``material``, ``role``
    (0 grain, 1 projectile), and when the run has them ``stress`` (4 components,
    Cauchy xx, yy, xy, zz, Pa), ``von_mises_stress`` (Pa), ``strain`` (4 components,
    Almansi). Point data: ``velocity`` (m/s) and ``displacement`` from frame 0 (m),
    3 components with z = 0. Points are the node positions of the frame (m, z = 0).
    out_dir : directory (created). frames : indices to write (default all).
    Returns the path of the PVD collection, whose time steps are the frame times (s).
    """
    import meshio

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _opened(run) as r:
        m = r.model
        idx = _frame_indices(r, frames)
        t = len(m.triangles)
        blocks = [(name, conn, sl) for name, conn, sl in
                  (("triangle", m.triangles, slice(0, t)), ("quad", m.quads, slice(t, m.n_elements)))
                  if len(conn)]
        cells = [(name, conn) for name, conn, _ in blocks]
        static = {"body": m.element_body, "material": m.element_material, "role": m.element_role.astype(np.int64)}
        ref = r.positions(0)
        entries = []
        for i in idx:
            fr = r.frame(i)
            cell = dict(static)
            if fr.stress is not None:
                cell["stress"] = fr.stress
                cell["von_mises_stress"] = _von_mises(fr.stress)
            if fr.strain is not None:
                cell["strain"] = fr.strain
            z = np.zeros((m.n_nodes, 1))
            mesh = meshio.Mesh(
                np.hstack([fr.positions, z]), cells,
                point_data={"velocity": np.hstack([fr.velocities, z]),
                            "displacement": np.hstack([fr.positions - ref, z])},
                cell_data={k: [v[sl] for _, _, sl in blocks] for k, v in cell.items()},
            )
            name = f"frame_{i:05d}.vtu"
            meshio.write(out / name, mesh, file_format="vtu")
            entries.append((fr.time, name))
    pvd = out / "run.pvd"
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{time!r}" group="" part="0" file={quoteattr(name)}/>' for time, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    pvd.write_text("\n".join(lines))
    log.info("wrote %d VTU frames and %s", len(entries), pvd)
    return pvd


# --------------------------------------------------------------------------- fields and geometry


def grain_field(run, frame, field, reference=None):
    """Per-grain values of a colouring field at one frame, (n_grains,) float64, grain order of ``model.grain_elements``.

    field : "speed" (mean node speed, m/s), "body" (body index), "von_mises" (von Mises
    stress over the element's Young's modulus, needs stress), "displacement" (mean
    node displacement from ``reference``, m; default frame 0).
    frame : a Frame of ``run``.
    """
    m = run.model
    g = m.grain_elements
    tri = m.triangles[g]
    if field == "speed":
        return np.linalg.norm(frame.velocities[tri], axis=-1).mean(axis=1)
    if field == "body":
        return m.triangle_body[g].astype(float)
    if field == "displacement":
        ref = run.positions(0) if reference is None else reference
        return np.linalg.norm(frame.positions[tri] - ref[tri], axis=-1).mean(axis=1)
    if field == "von_mises":
        if frame.stress is None:
            raise ValueError(f"field 'von_mises' needs element stress, and {run.path} has none "
                             "(switch stress output on in the scene)")
        modulus = m.materials[m.body_material[m.triangle_body[g]], 1]
        return _von_mises(frame.stress[g]) / modulus
    raise ValueError(f"field = {field!r}: must be one of {', '.join(FIELDS)}")


def _limits(field, values_max, values_min_positive, n_bodies):
    """Colour limits (vmin, vmax) of a field from the extremes of its values."""
    if field == "body":
        return 0.0, max(1.0, n_bodies - 1.0)
    if field == "von_mises":
        vmax = values_max if values_max > 0 else 1e-12
        vmin = max(vmax / 10**_LOG_DECADES, min(values_min_positive, vmax / 10))
        return vmin, vmax
    return 0.0, values_max if values_max > 0 else 1.0


def _norm_cmap(field, clim, n_bodies):
    if field == "body":
        base = colormaps["tab20"].colors
        nb = max(1, n_bodies)
        return Normalize(-0.5, nb - 0.5), ListedColormap([base[k % len(base)] for k in range(nb)])
    if field == "von_mises":
        return LogNorm(*clim), colormaps["magma"]
    return Normalize(*clim), colormaps["viridis"]


def _boundary_loop(model):
    """Node indices around the projectile's outline, (k,) int64 (longest closed loop); empty if no projectile."""
    e = model.projectile_elements
    t = len(model.triangles)
    polys = [model.triangles[i] if i < t else model.quads[i - t] for i in e]
    directed = [(int(a), int(b)) for p in polys for a, b in zip(p, np.roll(p, -1))]
    count = {}
    for a, b in directed:
        count[(min(a, b), max(a, b))] = count.get((min(a, b), max(a, b)), 0) + 1
    succ = {a: b for a, b in directed if count[(min(a, b), max(a, b))] == 1}
    loops, seen = [], set()
    for start in succ:
        if start in seen:
            continue
        loop, node = [], start
        while node not in seen and node in succ:
            seen.add(node)
            loop.append(node)
            node = succ[node]
        loops.append(loop)
    return np.array(max(loops, key=len) if loops else [], dtype=np.int64)


def projectile_path(run):
    """Projectile path: (times (k,) s, positions (k, 2) m), from ``/track`` or else the centroid of the
    projectile's nodes at every frame; None if the run has no projectile."""
    tr = run.track
    if tr is not None and len(tr.get("time", ())):
        return tr["time"], tr["position"]
    nodes = run.model.projectile_nodes
    if not len(nodes) or not run.n_frames:
        return None
    pos = run.file["frames/positions"]
    xy = np.array([pos[i][nodes].mean(axis=0) for i in range(run.n_frames)])
    return run.times, xy


def _bbox(points):
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p = p[np.isfinite(p).all(axis=1)]
    if not len(p):
        return np.array([np.inf, np.inf, -np.inf, -np.inf])
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def _union(a, b):
    return np.array([min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])])


def _view(box, xlim, ylim):
    """Axis limits from a data box (x0, y0, x1, y1) with a 4 % margin, overridden by xlim/ylim."""
    x0, y0, x1, y1 = box
    span = max(x1 - x0, y1 - y0, 1e-6)
    pad = 0.04 * span
    xl = tuple(xlim) if xlim is not None else (x0 - pad, x1 + pad)
    yl = tuple(ylim) if ylim is not None else (y0 - pad, y1 + pad)
    return xl, yl


def _clip_half(poly, normal, point):
    """The part of polygon ``poly`` (k, 2) on the solid side n.(x - p) <= 0 (Sutherland-Hodgman)."""
    out = []
    d = (poly - point) @ normal
    for k in range(len(poly)):
        a, b, da, db = poly[k], poly[(k + 1) % len(poly)], d[k], d[(k + 1) % len(poly)]
        if da <= 0:
            out.append(a)
        if (da < 0 < db) or (db < 0 < da):
            out.append(a + (b - a) * (da / (da - db)))
    return np.array(out).reshape(-1, 2)


def _draw_obstacles(ax, model, xl, yl):
    """Half-planes as grey solid regions with their boundary line, polygons as grey patches (t = 0)."""
    box = np.array([[xl[0], yl[0]], [xl[1], yl[0]], [xl[1], yl[1]], [xl[0], yl[1]]])
    for name, verts, normal, point in zip(model.obstacle_names, model.obstacle_vertices, model.obstacle_normal,
                                          model.obstacle_point):
        if np.isfinite(normal).all():
            solid = _clip_half(box, normal / np.linalg.norm(normal), point)
            if len(solid) < 3:
                continue
            ax.add_patch(Polygon(solid, closed=True, facecolor="0.85", edgecolor="none", zorder=0.5))
            on = solid[np.abs((solid - point) @ normal) <= 1e-9 * max(1.0, np.abs(solid).max())]
            if len(on) >= 2:
                direction = np.array([-normal[1], normal[0]])
                s = on @ direction
                ax.plot(on[[s.argmin(), s.argmax()], 0], on[[s.argmin(), s.argmax()], 1], color="k", lw=1.0,
                        zorder=0.6, gid=f"obstacle:{name}")
        else:
            v = verts[np.isfinite(verts).all(axis=1)]
            if len(v) >= 3:
                ax.add_patch(Polygon(v, closed=True, facecolor="0.6", edgecolor="k", lw=1.0, zorder=0.6,
                                     gid=f"obstacle:{name}"))


class _Snapshot:
    """The artists of one snapshot, updatable frame by frame (what movies redraw)."""

    def __init__(self, ax, run, field, clim, xl, yl, path):
        m = run.model
        self.run, self.field, self.path = run, field, path
        self.tri = m.triangles[m.grain_elements]
        self.loop = _boundary_loop(m)
        self.reference = run.positions(0)
        norm, cmap = _norm_cmap(field, clim, m.n_bodies)
        self.grains = PolyCollection(np.zeros((len(self.tri), 3, 2)), array=np.zeros(len(self.tri)), cmap=cmap,
                                     norm=norm, edgecolors="face", linewidths=0.2, zorder=1)
        ax.add_collection(self.grains)
        self.outline = None
        if len(self.loop):
            self.outline = Polygon(np.zeros((len(self.loop), 2)), closed=True, facecolor=(0.8, 0.8, 0.8, 0.7),
                                   edgecolor="k", lw=1.2, zorder=3, label="projectile")
            ax.add_patch(self.outline)
        self.trail = None
        if path is not None:
            (self.trail,) = ax.plot([], [], color="crimson", lw=1.2, zorder=4, label="projectile path")
        _draw_obstacles(ax, m, xl, yl)
        ax.set_xlim(*xl)
        ax.set_ylim(*yl)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self.ax = ax

    def update(self, frame):
        """Redraw for ``frame`` (a Frame of the run)."""
        values = grain_field(self.run, frame, self.field, self.reference)
        if self.field == "von_mises":
            values = np.maximum(values, self.grains.norm.vmin)
        self.grains.set_verts(frame.positions[self.tri])
        self.grains.set_array(values)
        if self.outline is not None:
            self.outline.set_xy(frame.positions[self.loop])
        if self.trail is not None:
            times, xy = self.path
            k = int(np.searchsorted(times, frame.time, side="right"))
            self.trail.set_data(xy[:k, 0], xy[:k, 1])
        which = "flight in closed form" if frame.index < 0 else f"frame {frame.index}"
        self.ax.set_title(f"{self.run.kind}, {which}, t = {frame.time * 1e3:.3f} ms")


def _scan(run, idx, field, want_box):
    """Colour limits of ``field`` and the data bounding box over frames ``idx``."""
    vmax, vmin_pos = 0.0, np.inf
    box = np.array([np.inf, np.inf, -np.inf, -np.inf])
    ref = run.positions(0)
    for i in idx:
        fr = run.frame(i)
        if field != "body":
            v = grain_field(run, fr, field, ref)
            if len(v):
                vmax = max(vmax, float(np.nanmax(v)))
                pos = v[v > 0]
                if len(pos):
                    vmin_pos = min(vmin_pos, float(pos.min()))
        if want_box:
            box = _union(box, _bbox(fr.positions))
    return _limits(field, vmax, vmin_pos, run.model.n_bodies), box


def _figure(xl, yl, dpi=100):
    """A Figure sized to the view's aspect ratio, with its colourbar placement."""
    aspect = (yl[1] - yl[0]) / max(xl[1] - xl[0], 1e-12)
    horizontal = aspect < 0.9
    width = 8.0 if horizontal else 6.5
    height = float(np.clip(width * 0.9 * aspect + (2.1 if horizontal else 0.8), 2.5, 10.0))
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, ("bottom" if horizontal else "right")


def _setup(run, idx, field, xlim, ylim, ax=None, dpi=100):
    if field not in FIELDS:
        raise ValueError(f"field = {field!r}: must be one of {', '.join(FIELDS)}")
    m = run.model
    path = projectile_path(run)
    clim, box = _scan(run, idx, field, want_box=xlim is None or ylim is None)
    if m.bin_width > 0 and m.bin_depth > 0:
        box = _union(box, np.array([0.0, 0.0, m.bin_width, m.bin_depth]))
    if path is not None:
        # The path's centres up to the last frame, a radius round (the disk of a flight computed
        # in closed form is drawn on it before frame 0).
        last = float(run.times[idx].max())
        r = m.projectile_radius if math.isfinite(m.projectile_radius) else 0.0
        box = _union(box, _bbox(path[1][path[0] <= last]) + np.array([-r, -r, r, r]))
    xl, yl = _view(box, xlim, ylim)
    if ax is None:
        fig, where = _figure(xl, yl, dpi)
        ax = fig.add_subplot()
    else:
        fig, where = ax.figure, "right"
    snap = _Snapshot(ax, run, field, clim, xl, yl, path)
    fig.colorbar(snap.grains, ax=ax, location=where, shrink=0.8, label=_LABELS[field])
    if snap.outline is not None or snap.trail is not None:
        ax.legend(loc="upper right", fontsize="small", framealpha=0.8)
    return fig, snap


def snapshot_figure(run, frame=-1, field="speed", ax=None, xlim=None, ylim=None) -> Figure:
    """A figure of one frame: grains coloured by ``field``, projectile outline and path, bin walls.

    field : "speed" (m/s), "body", "von_mises" (over the grain modulus, log scale; needs
    stress), "displacement" (m, from frame 0). frame : index (negative from the end).
    ax : draw into this Axes instead of a new Figure. xlim, ylim : (min, max) m; default
    the bin and everything in the frame. Returns the Figure.
    """
    with _opened(run) as r:
        i = _frame_indices(r, [frame])[0]
        fig, snap = _setup(r, [i], field, xlim, ylim, ax=ax)
        snap.update(r.frame(i))
    return fig


# --------------------------------------------------------------------------- movies


def _ffmpeg_path():
    """The ffmpeg executable shipped in the ``imageio-ffmpeg`` wheel (or the one ``IMAGEIO_FFMPEG_EXE`` names)."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


class _FfmpegSink:
    """Pipes raw RGBA frames to ffmpeg (H.264, yuv420p; odd sizes padded to even)."""

    def __init__(self, exe, path, fps, size):
        w, h = size
        self.path = path
        self._err = tempfile.TemporaryFile()
        cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{w}x{h}",
               "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264",
               "-pix_fmt", "yuv420p", str(path)]
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._err)

    def write(self, rgba):
        try:
            self._proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
        except BrokenPipeError:  # ffmpeg stopped early: report its own message
            self.close()
            raise RuntimeError(f"ffmpeg closed its input while writing {self.path}") from None

    def close(self):
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        try:
            proc.stdin.close()
        except BrokenPipeError:
            pass
        code = proc.wait()
        self._err.seek(0)
        message = self._err.read().decode(errors="replace").strip()
        self._err.close()
        if code:
            raise RuntimeError(f"ffmpeg failed writing {self.path} (exit {code}): {message}")


class _GifSink:
    """Streams frames into a looping GIF with one palette taken from the first frame (which holds the colourbar)."""

    def __init__(self, path, fps):
        self.path = path
        self._ms = max(10, int(round(1000.0 / fps)))
        self._fp = open(path, "wb")
        self._palette = None

    def write(self, rgba):
        from PIL import GifImagePlugin, Image

        rgb = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
        if self._palette is None:
            im = rgb.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            header, _ = GifImagePlugin.getheader(im, info={"loop": 0, "duration": self._ms})
            self._fp.write(b"".join(header))
            self._palette = im
        else:
            im = rgb.quantize(palette=self._palette, dither=Image.Dither.NONE)
        self._fp.write(b"".join(GifImagePlugin.getdata(im, duration=self._ms)))

    def close(self):
        self._fp.write(b";")
        self._fp.close()


def _rgba(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())


def flight_frames(run):
    """Frames of an impact's flight computed in closed form (``run.ballistic_approach``), at the
    run's frame interval from t = 0 up to its first frame, one at a time: the bed as frame 0
    holds it (it was held so), the disk translated along the track's closed-form samples.
    Index -1, step 0; none for a run without such a flight."""
    from dataclasses import replace

    from .scene import from_toml

    tr = run.track
    flight = float(tr.attrs.get("flight_closed_form_s", 0.0)) if tr is not None else 0.0
    disk = run.model.projectile_nodes
    if flight <= 0.0 or not len(disk):
        return
    first = run.frame(0)
    dt = from_toml(run.scene_text).outputs.frame_interval
    t, xy = np.asarray(tr["time"]), np.asarray(tr["position"])

    def centre(time):
        return np.array([np.interp(time, t, xy[:, k]) for k in range(2)])

    for time in np.arange(0.0, flight - 0.5 * dt, dt):
        positions = first.positions.copy()
        positions[disk] += centre(time) - centre(first.time)
        yield replace(first, index=-1, time=float(time), step=0, positions=positions)


def export_movie(run, path, field="speed", fps=20, dpi=100, frames=None, xlim=None, ylim=None) -> Path:
    """A movie of the run coloured by ``field`` (see ``snapshot_figure``), with the projectile path.

    MP4 (H.264, yuv420p) through the ffmpeg of the ``imageio-ffmpeg`` wheel; a GIF written
    by Pillow when ``path`` ends in ``.gif``; a path without a suffix gets ``.mp4``. Any
    other suffix is given to ffmpeg, which picks the container from it. Colour limits and
    axes are fixed over the movie.
    fps : frames per second. dpi : pixels per inch. frames : indices (default all, after the
    frames of a flight computed in closed form, :func:`flight_frames`).
    Returns the path written.
    """
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps = {fps!r}: must be a finite number > 0 (frames per second)")
    path = Path(path)
    if path.suffix == "":
        path = path.with_suffix(".mp4")
    exe = None if path.suffix.lower() == ".gif" else _ffmpeg_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    with _opened(run) as r:
        idx = _frame_indices(r, frames)
        fig, snap = _setup(r, idx, field, xlim, ylim, dpi=dpi)
        sink = None
        try:
            for frame in itertools.chain(flight_frames(r) if frames is None else (), (r.frame(i) for i in idx)):
                snap.update(frame)
                rgba = _rgba(fig)
                if sink is None:
                    size = (rgba.shape[1], rgba.shape[0])
                    sink = _FfmpegSink(exe, path, fps, size) if exe else _GifSink(path, fps)
                sink.write(rgba)
        finally:
            if sink is not None:
                sink.close()
    log.info("wrote %s (%d frames)", path, len(idx))
    return path


# --------------------------------------------------------------------------- energies


def energy_figure(run) -> Figure:
    """The energy ledger over time (J, every non-zero term) and the relative balance error on a second panel."""
    with _opened(run) as r:
        e = r.energies
        name = r.path.name
        thickness = r.model.thickness
    if not e or not len(e.get("time", ())):
        raise ValueError(f"{name}: no energy records (switch the energy ledger on in the scene)")
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    t = e["time"]
    for term, values in e.items():
        if term in ("step", "time", "balance_relative"):
            continue
        if np.any(values != 0):
            style = "--" if term == "balance_error" else "-"
            top.plot(t, values, style, lw=1.2, label=term.replace("_", " "))
    top.set_ylabel(f"energy (J, per {thickness:g} m thickness)")
    top.legend(fontsize="small", ncols=2)
    top.set_title(f"{name}: energy ledger")
    top.grid(alpha=0.3)
    if "balance_relative" in e:
        bottom.plot(t, e["balance_relative"], color="k", lw=1.0)
    bottom.axhline(0.0, color="0.5", lw=0.5)
    bottom.set_ylabel("relative balance error (-)")
    bottom.set_xlabel("time (s)")
    bottom.grid(alpha=0.3)
    return fig


__all__ = ["export_vtk", "snapshot_figure", "export_movie", "energy_figure", "grain_field", "projectile_path",
           "FIELDS"]
