"""Scene options for many runs: fidelity presets and the compression of frames."""

import h5py
import numpy as np
import pytest

from dfem.impact import impact
from dfem.io import open_run
from dfem.scene import FIDELITY, SceneError, from_dict, from_toml, preset, to_toml
from dfem.settle import settle
from tiny import TINY



def _knobs(scene):
    n = scene.numerics
    return {"numerics": {"dt_safety": n.dt_safety, "penalty_scale": n.penalty_scale,
                         "contact_resolution": n.contact_resolution, "local_damping": n.local_damping},
            "projectile": {"refinement": scene.projectile.refinement}}


@pytest.mark.parametrize("name", sorted(FIDELITY))
def test_a_fidelity_preset_sets_the_knobs_the_scene_does_not(name):
    s = from_toml(f'preset = "small"\nfidelity = "{name}"\n')
    assert s.fidelity == name and _knobs(s) == FIDELITY[name]
    # A knob given in the same file wins over the preset; the others still follow it.
    mine = from_toml(f'fidelity = "{name}"\n[numerics]\ndt_safety = 0.3\n')
    assert mine.numerics.dt_safety == 0.3
    assert mine.projectile.refinement == FIDELITY[name]["projectile"]["refinement"]
    assert mine.numerics.local_damping == FIDELITY[name]["numerics"]["local_damping"]
    # Written out and read back: the same scene (every knob is then explicit).
    assert from_toml(to_toml(mine)) == mine
    assert _knobs(preset("paper").with_fidelity(name)) == FIDELITY[name]


def test_balanced_is_the_default_and_the_presets_order_cost():
    assert _knobs(preset("paper")) == FIDELITY["balanced"]
    fast, ref = FIDELITY["fast"]["numerics"], FIDELITY["reference"]["numerics"]
    # A larger step factor and fewer steps per contact are cheaper: fast <= balanced <= reference in steps.
    assert fast["dt_safety"] >= FIDELITY["balanced"]["numerics"]["dt_safety"] >= ref["dt_safety"]
    assert fast["contact_resolution"] <= ref["contact_resolution"]


def test_bad_fidelity_and_compression_are_named():
    with pytest.raises(SceneError, match="fidelity = 'turbo': must be unset or one of 'fast', 'balanced', 'reference'"):
        from_toml('fidelity = "turbo"\n')
    with pytest.raises(SceneError) as e:
        from_dict({"outputs": {"compression": "zstd", "compression_level": 0}})
    assert any("outputs.compression = 'zstd'" in p for p in e.value.problems)
    assert any("outputs.compression_level = 0" in p for p in e.value.problems)


def test_compressed_frames_read_back_identical_and_smaller(tmp_path):
    bed = tmp_path / "bed.h5"
    settle(from_toml(TINY), bed, quiet=True)
    with open_run(bed) as b:
        base = from_toml(b.scene_text)
    files = {}
    for name in ("none", "gzip", "lzf"):
        scene = from_dict({"projectile": {"start_height": 0.002, "angle_deg": 70.0, "speed": 2.0}, "run": {"duration": 0.003},
                           "outputs": {"frame_interval": 0.001, "compression": name}}, base=base)
        files[name] = tmp_path / f"{name}.h5"
        impact(bed, files[name], scene, quiet=True)
    with h5py.File(files["none"], "r") as plain:
        ref = {k: plain[f"frames/{k}"][()] for k in ("positions", "velocities", "stress")}
        plain_bytes = sum(plain[f"frames/{k}"].id.get_storage_size() for k in ref)
        assert plain["frames/positions"].compression is None
    for name in ("gzip", "lzf"):
        with h5py.File(files[name], "r") as f:
            assert f["frames/positions"].compression == name
            for k, v in ref.items():
                assert np.array_equal(f[f"frames/{k}"][()], v), (name, k)  # lossless, same run bit for bit
            assert sum(f[f"frames/{k}"].id.get_storage_size() for k in ref) < plain_bytes
        with open_run(files[name]) as run:
            run.verify()  # checksums are of the data, not of its encoding
