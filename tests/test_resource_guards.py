"""Resource guards seen from Python: scenes and models too large for the memory
available are refused before anything is allocated, saying how much they would
need and how much there is; a step below the floor is refused by name; the
energy history stays bounded; Ctrl-C stops a long ``step(n)`` whatever its
progress interval.
"""

import os
import signal
import threading

import numpy as np
import pytest

import core_scenes as cs
from dfem import _core, cli
from dfem.bed import pour
from dfem.resources import ResourceError, check_scene, scene_memory
from dfem.scene import from_dict

GIB = 2**30


def custom_grain(size):
    return {"shape": "custom", "size": size, "vertices": [[0.0, 0.0], [size, 0.0], [0.0, size]]}


def test_the_limit_variable_sets_the_memory_available(monkeypatch):
    monkeypatch.setenv("DFEM_MEMORY_LIMIT", "12345")
    assert _core.available_memory() == 12345
    monkeypatch.delenv("DFEM_MEMORY_LIMIT")
    avail = _core.available_memory()
    assert avail is None or avail > 0


@pytest.mark.parametrize("bed", [
    {"width": 100.0, "depth": 100.0},  # a 100 m x 100 m bin: 1.7e9 grains of 3 mm
    {"grain": custom_grain(3e-9)},  # the study's bin of 3-nanometre grains: 8.5e15 grains
], ids=["100 m bin", "3 nm grain"])
def test_a_scene_beyond_any_machine_is_refused_before_pouring(bed):
    scene = from_dict({"bed": bed})
    # A grain holds at least its three nodes' positions and velocities (4 x 3 x 16 bytes).
    assert scene_memory(scene) >= scene.bed.grain_count() * 4 * 3 * 16
    with pytest.raises(ResourceError, match=r"would need about .* of memory, but .* is available") as err:
        pour(scene)
    assert "bed.width" in str(err.value) and "grains" in str(err.value)


def test_ten_million_grains_are_refused_on_a_smaller_machine(monkeypatch):
    scene = from_dict({"bed": {"width": 10.0, "depth": 6.0}})  # 0.75 x 60 m^2 / 4.5e-6 m^2 = 1e7 grains
    assert scene.bed.grain_count() == 10_000_000
    # At least 192 bytes a grain (its nodes' positions and velocities): 1.9 GB, above a 1 GiB machine.
    monkeypatch.setenv("DFEM_MEMORY_LIMIT", str(GIB))
    with pytest.raises(ResourceError, match=r"1e\+07 grains .* but 1 GiB is available"):
        check_scene(scene)
    monkeypatch.setenv("DFEM_MEMORY_LIMIT", str(2**50))  # a petabyte: it fits
    check_scene(scene)


def test_the_cli_refuses_a_huge_bed_in_one_line_with_exit_2(tmp_path, capsys):
    toml = tmp_path / "huge.toml"
    toml.write_text("[bed]\nwidth = 100.0\ndepth = 100.0\n")
    out = tmp_path / "bed.h5"
    try:
        status = cli.main(["settle", str(toml), "-o", str(out), "--quiet"])
    except SystemExit as e:
        status = e.code
    err = capsys.readouterr().err
    assert status == cli.EXIT_INPUT, err
    assert err.count("\n") == 1 and "would need about" in err and "available" in err


def test_a_model_too_large_for_the_memory_is_refused_by_the_engine(monkeypatch):
    monkeypatch.setenv("DFEM_MEMORY_LIMIT", "1000")  # bytes: not even one grain fits
    with pytest.raises(ValueError, match=r"model of 3 nodes, 1 triangles.*would need about .* but .* is available"):
        cs.one_grain().build()
    monkeypatch.delenv("DFEM_MEMORY_LIMIT")
    cs.one_grain().build()


def test_a_step_below_the_floor_is_refused_by_name():
    s = cs.one_grain()
    kw = s.arrays()
    kw["materials"][cs.GRAIN, 1] = 1e300  # the wave 1e145 times faster: no step left
    with pytest.raises(ValueError, match=r"^time_step_collapse: .*config\.dt_min = 1\.0e-12 s.*element limit"):
        _core.Simulation(**kw)
    with pytest.raises(ValueError, match="config.dt_min"):
        s.build({"dt_min": 0.0})
    with pytest.raises(ValueError, match=r"config\.dt = 1e-13 s: must be >= config\.dt_min"):
        s.build({"dt": 1e-13})


def test_the_energy_history_is_bounded_and_evenly_thinned():
    sim = cs.grain_on_floor(config={"history_limit": 16})
    sim.step(1000)
    h = sim.energy_history()
    stride = sim.history_stride
    assert len(h["step"]) <= 16 and stride & (stride - 1) == 0  # a power of two
    assert h["step"][0] == 0 and np.all(np.diff(h["step"]) == stride) and h["step"][-1] + stride >= 1000
    sim.energy_history(clear=True)
    assert sim.history_stride == 1


def test_ctrl_c_stops_a_long_step_whose_progress_interval_is_the_whole_run():
    sim = cs.pile_sim(4, 3)
    n = 10**9  # hours of steps, in one chunk as far as progress goes
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            sim.step(n, every=n)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, old)
    stopped = sim.step_count
    assert 0 < stopped < n
    assert np.all(np.isfinite(sim.positions))
    sim.step(10)  # it goes on
    assert sim.step_count == stopped + 10
