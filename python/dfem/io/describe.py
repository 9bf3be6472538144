"""``describe``: what ``dfem info FILE`` prints about a run file."""

from __future__ import annotations

import os
from pathlib import Path

import h5py

from .layout import _ROOT_ATTRS, DamagedFileError
from .reader import Run


def _size(nbytes) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if nbytes < 1000 or unit == "GB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.1f} {unit}"
        nbytes /= 1000.0


def describe(path) -> str:
    """A human-readable summary of a run file (what ``dfem info FILE`` prints).

    Kind, status and stop reason, model counts, frames and their time span, every
    dataset with its shape, energies, track, checkpoint, summary keys, size on disk.
    Works on files still being written or left by an interrupted run.
    """
    path = Path(path)
    with Run(path) as run:
        f = run.file
        a = run.attrs
        m = run.model
        lines = [f"{path}: dfem {a['kind']} file (format {a['format_version']}, written by dfem "
                 f"{a.get('dfem_version', '?')}, created {a.get('created', '?')})"]
        lines.append(f"status: {a['status']}")
        lines.append(f"stop reason: {a.get('stop_reason') or '-'}")
        lines.append(f"seed: {a.get('seed', '?')}")
        extra = {k: v for k, v in a.items() if k not in _ROOT_ATTRS}
        for k, v in extra.items():
            lines.append(f"{k}: {v}")
        n_proj = len(m.projectile_elements)
        proj = "no projectile" if m.projectile_body < 0 else (
            f"projectile body {m.projectile_body} ({n_proj} elements, radius {m.projectile_radius * 1e3:.4g} mm)")
        lines.append(f"model: {m.n_nodes} nodes, {m.n_elements} elements ({len(m.triangles)} triangles, "
                     f"{len(m.quads)} quads), {m.n_bodies} bodies, {m.n_grains} grains, {proj}")
        lines.append(f"bin: {m.bin_width:g} m x {m.bin_depth:g} m, thickness {m.thickness:g} m; obstacles: "
                     f"{', '.join(m.obstacle_names) or 'none'}")
        if run.n_frames:
            t, s = run.times, run.steps
            lines.append(f"frames: {run.n_frames}, t = {t[0]:.6g} .. {t[-1]:.6g} s, steps {s[0]} .. {s[-1]}")
        else:
            lines.append("frames: 0")
        try:
            e = run.energies
        except DamagedFileError as err:
            e = {}
            lines.append(f"energies: DAMAGED ({err})")
        if e and len(e["time"]):
            tail = ""
            if "balance_relative" in e:
                tail = f", final balance_relative {e['balance_relative'][-1]:.3g}"
            lines.append(f"energies: {len(e['time'])} records, t = {e['time'][0]:.6g} .. {e['time'][-1]:.6g} s{tail}")
        try:
            tr = run.track
        except DamagedFileError as err:
            tr = None
            lines.append(f"track: DAMAGED ({err})")
        if tr is not None:
            span = f", t = {tr['time'][0]:.6g} .. {tr['time'][-1]:.6g} s" if len(tr.get("time", ())) else ""
            attrs = ", ".join(f"{k} = {v}" for k, v in tr.attrs.items())
            lines.append(f"track: {len(tr.get('time', ()))} samples{span}" + (f"; {attrs}" if attrs else ""))
        try:
            ck = run.checkpoint
        except DamagedFileError as e:
            ck, damaged = None, str(e)
        else:
            damaged = None
        if ck is not None:
            state, meta = ck
            lines.append(f"checkpoint: frame {meta['frame']}, step {meta['step']}, t = {meta['time']:.6g} s, "
                         f"{_size(len(state))}")
        elif damaged:
            lines.append(f"checkpoint: DAMAGED ({damaged})")
        elif "checkpoint" in f:
            lines.append("checkpoint: invalid (interrupted while being written)")
        try:
            summary = run.summary
        except DamagedFileError as e:
            lines.append(f"summary: DAMAGED ({e})")
            summary = None
        if summary is not None:
            lines.append(f"summary keys: {', '.join(summary) if isinstance(summary, dict) else type(summary).__name__}")
        lines.append("datasets:")
        items = []
        f.visititems(lambda name, obj: items.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
        width = max((len(name) for name, _ in items), default=0) + 1
        for name, ds in items:
            dtype = "str" if h5py.check_string_dtype(ds.dtype) else str(ds.dtype)
            lines.append(f"  /{name:<{width}} {str(ds.shape):<18} {dtype}")
    lines.append(f"size on disk: {_size(os.path.getsize(path))}")
    return "\n".join(lines)
