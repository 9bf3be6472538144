"""From an impact file to the analysis' :class:`~dfem.analysis.ImpactRecord`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .analysis import FieldFrame, ImpactRecord, Track
from .io import open_run
from .impact import LEFT_BIN
from .scene import from_toml

# Frames with stress or contacts handed to the stress maps and force networks.
MAX_FIELD_FRAMES = 4


def impact_record(path: str | Path, label: str | None = None) -> ImpactRecord:
    """Everything the analysis needs from the impact file `path`.

    The whole file is verified first (:meth:`dfem.io.Run.verify`). Grains are the
    triangles whose body is a grain; the pre-impact bed is frame 0
    and the post-impact bed the last frame; up to four evenly spaced frames with
    stress (or contacts) become field frames.
    """
    with open_run(path) as run:
        run.verify()  # every checksum: a damaged file is refused, not analysed
        if run.kind != "impact":
            raise ValueError(f"{path}: is a {run.kind!r} file; analysis needs an impact file (dfem impact)")
        if run.track is None or run.n_frames < 2:
            raise ValueError(f"{path}: has no projectile track or fewer than two frames (was the run interrupted at once?)")
        scene = from_toml(run.scene_text)
        m = run.model
        grains = m.grain_elements
        tri = m.triangles[grains]
        tr = run.track
        track = Track(
            time=np.asarray(tr["time"]),
            position=np.asarray(tr["position"]),
            velocity=np.asarray(tr["velocity"]),
            spin=np.asarray(tr["spin"]),
            in_contact=np.asarray(tr["in_contact"], dtype=bool),
            contact_force=np.asarray(tr["contact_force"]),
            radius=float(m.projectile_radius),
        )
        frames = []
        fields = []
        with_fields = [k for k in range(run.n_frames) if run.frame(k).stress is not None or run.frame(k).contacts is not None]
        pick = set(np.asarray(with_fields)[np.linspace(0, len(with_fields) - 1, min(MAX_FIELD_FRAMES, len(with_fields))).astype(int)].tolist()) if with_fields else set()
        for k in range(run.n_frames):
            f = run.frame(k)
            v = f.positions[tri]
            frames.append((f.time, v))
            if k in pick:
                stress = f.stress[grains] if f.stress is not None else None
                fields.append(FieldFrame(time=f.time, vertices=v, stress=stress, contacts=f.contacts))
        p = scene.projectile
        mass, inertia = projectile_mass_properties(m, scene)
        summary = run.summary or {}
        decided_at, decided_by = summary.get("decided_at_s"), summary.get("class_decided_by")
        return ImpactRecord(
            vertices_pre=frames[0][1],
            vertices_post=frames[-1][1],
            track=track,
            bin_bounds=(0.0, float(m.bin_width), 0.0),
            angle_deg=p.angle_deg,
            speed=p.speed,
            gravity=scene.gravity.g,
            grain_modulus=scene.materials.grain.youngs_modulus,
            aim_x=float(tr.attrs["aim_x"]) if "aim_x" in tr.attrs else None,
            frames=tuple(frames[1:-1]),
            energy_time=np.asarray(tr["time"]),
            kinetic=_projectile_kinetic(track, mass, inertia),
            projectile_mass=mass,
            projectile_inertia=inertia,
            fields=tuple(fields),
            label=label or Path(path).stem,
            bed_label=Path(str(run.attrs.get("bed_source", ""))).stem or None,  # a name ("AA"), not a path
            rest_time=scene.run.rest_time,
            left_bin=str(decided_by if decided_by is not None else run.attrs.get("stop_reason", "")) == LEFT_BIN,
            decided_at=decided_at,
        )


def projectile_mass_properties(model, scene) -> tuple[float, float]:
    """Mass (kg) and polar moment of inertia about its centroid (kg m^2) of the run's
    projectile, from its mesh in the run file (the polygon the engine integrates, not pi r^2):
    the moment of its lumped node masses, what the engine turns it with, rigid or deformable
    (8 % above the 32-quad polygon's exact moment)."""
    from .projectile import lumped_mass_properties

    quads = model.quads[model.quad_body == model.projectile_body]
    return lumped_mass_properties(model.nodes0, quads, scene.materials.disk.density, model.thickness)


def _projectile_kinetic(track: Track, mass: float, inertia: float) -> np.ndarray:
    """Kinetic energy of the disk's rigid motion, translation + rotation with its mesh's `mass` (kg)
    and `inertia` (kg m^2, :func:`projectile_mass_properties`), J."""
    v2 = (track.velocity**2).sum(axis=1)
    return 0.5 * mass * v2 + 0.5 * inertia * track.spin**2
