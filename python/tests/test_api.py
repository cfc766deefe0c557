"""The Python API against the CLI: configs and their errors, runs with the CLI's hash,
arrays, frames, sweeps, the GIL and Ctrl-C.

The CLI is PANFLOW_BIN, or target/ci/panflow, or target/release/panflow (the README's
test command builds the first).
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import panflow

ROOT = Path(__file__).resolve().parents[2]


def cli() -> str:
    for p in [os.environ.get("PANFLOW_BIN"), ROOT / "target/ci/panflow", ROOT / "target/release/panflow"]:
        if p and Path(p).is_file():
            return str(p)
    pytest.fail("no panflow binary: build it (cargo build --profile ci) or set PANFLOW_BIN")


def cli_run(tmp_path: Path, *args: str) -> dict:
    out = tmp_path / "cli"
    subprocess.run([cli(), "run", *args, "--out", str(out), "-q"], check=True, capture_output=True)
    return json.loads((out / "summary.json").read_text())


# --- configs -------------------------------------------------------------------------


def test_the_default_config_is_the_papers_pan_and_reads_back():
    cfg = panflow.Config()
    assert cfg["scene"] == "pan"
    assert cfg["particles.n"] == 2175
    assert cfg["forcing.frequency_hz"] == 25.5
    assert panflow.Config.from_toml(cfg.to_toml()) == cfg


def test_fields_are_set_by_name_and_read_back():
    cfg = panflow.Config()
    cfg["forcing.frequency_hz"] = 27
    cfg.set("forcing.alpha_deg", 0.0).set("engine.kind", "reference").set("run.bottom_map", True)
    cfg["ball.velocity"] = [0, 0, 0.3]
    assert cfg["forcing.frequency_hz"] == 27.0
    assert cfg["forcing.alpha_deg"] == 0.0
    assert cfg["engine.kind"] == "reference"
    assert cfg["run.bottom_map"] is True
    assert cfg["ball.velocity"] == [0.0, 0.0, 0.3]
    other = cfg.copy()
    other["forcing.alpha_deg"] = 90
    assert cfg["forcing.alpha_deg"] == 0.0


def test_a_config_file_loads_and_a_missing_one_is_named(tmp_path):
    box = panflow.Config.from_file(ROOT / "configs/box.toml")
    assert box["scene"] == "box"
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        panflow.Config.from_file(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[particles]\nn = 'many'\n")
    with pytest.raises(panflow.ConfigError, match="particles.n"):
        panflow.Config.from_file(bad)


@pytest.mark.parametrize(
    "key, value, named",
    [
        ("particles.nn", 5, "particles.nn"),  # unknown field
        ("forcing.frequency_hz", "fast", "forcing.frequency_hz"),  # wrong type
        ("particles.n", 2.5, "particles.n"),  # wrong type: not whole
        ("forcing.frequency_hz", -1.0, "forcing.frequency_hz"),  # out of range
        ("run.duration", float("nan"), "run.duration"),  # not finite
        ("engine.kind", "fastest", "engine.kind"),  # not one of the words
    ],
)
def test_a_refused_field_raises_a_value_error_naming_it_and_changes_nothing(key, value, named):
    cfg = panflow.Config()
    before = cfg.to_toml()
    with pytest.raises(panflow.ConfigError, match=named.replace(".", r"\.")) as e:
        cfg[key] = value
    assert isinstance(e.value, ValueError)
    assert cfg.to_toml() == before


def test_reading_an_unknown_field_or_setting_an_odd_value_is_refused():
    cfg = panflow.Config()
    with pytest.raises(KeyError, match="forcing.nope"):
        cfg["forcing.nope"]
    with pytest.raises(KeyError):
        cfg["forcing"]  # a section, not a field
    with pytest.raises(panflow.ConfigError, match="dict"):
        cfg["forcing.frequency_hz"] = {"a": 1}


def test_the_reference_lists_every_field_with_unit_default_and_range():
    ref = {f["name"]: f for f in panflow.config_reference()}
    # The same fields as docs/config.md, generated from the same list.
    page = (ROOT / "docs/config.md").read_text()
    listed = [line.split("`")[1] for line in page.splitlines() if line.startswith("| `")]
    assert sorted(ref) == sorted(listed)
    f = ref["forcing.frequency_hz"]
    assert f["unit"] == "Hz" and f["default"] == 25.5 and f["allowed"] and f["meaning"]
    assert ref["engine.kind"]["default"] == "lazy"
    # Every field reads back from a config by its name.
    cfg = panflow.Config()
    for name, field in ref.items():
        assert cfg[name] == field["default"], name


# --- runs ----------------------------------------------------------------------------


def test_the_default_pan_gives_the_clis_hash_and_arrays(tmp_path):
    r = panflow.run(progress=False)
    s = cli_run(tmp_path)
    assert r.final_state_hash == s["final_state_hash"]
    assert r.summary["events"] == s["events"]
    assert r.out is None
    assert r.omega_t == s["omega_t"]["mean"] and r.omega_r_err == s["omega_r"]["stderr"]
    st = r.state
    n = s["n"]
    for a in (st.positions, st.velocities, st.spins):
        assert a.shape == (n, 3) and a.dtype == np.float64 and a.flags.writeable
    assert st.radii.shape == (n,) and st.radii.dtype == np.float64
    assert np.all(st.radii == 0.5 * 0.0115)
    assert st.ids.dtype == np.int64 and np.array_equal(st.ids, np.arange(n))
    assert st.time == pytest.approx(s["sim_time"])
    # The arrays are the final state's bits (the same file the CLI wrote).
    cli_frame = next(panflow.read_frames(tmp_path / "cli/final_state.xyz"))
    assert np.array_equal(cli_frame.positions, st.positions)
    assert np.array_equal(cli_frame.spins, st.spins)


def test_the_box_and_the_ball_give_the_clis_hash(tmp_path):
    box = panflow.Config.from_file(ROOT / "configs/box.toml")
    box["particles.n"] = 500
    box["run.equilibrate"] = 2.0
    box["run.duration"] = 3.0
    r = panflow.run(box, out=tmp_path / "py-box", progress=False)
    s = cli_run(tmp_path / "b", str(ROOT / "configs/box.toml"), "--set", "particles.n=500",
                "--set", "run.equilibrate=2", "--set", "run.duration=3")
    assert r.final_state_hash == s["final_state_hash"] and r.summary["events"] == s["events"]
    assert r.out == str(tmp_path / "py-box") and (tmp_path / "py-box/summary.json").is_file()
    assert r.omega_r is None
    ball = panflow.Config()
    ball["scene"] = "ball"
    r = panflow.run(ball, progress=False)
    s = cli_run(tmp_path / "c", "--set", "scene=ball")
    assert r.final_state_hash == s["final_state_hash"] and r.summary["events"] == s["events"]
    assert r.state.positions.shape == (1, 3)


def test_a_failed_run_raises_panflow_error(tmp_path):
    broken = tmp_path / "broken.xyz"
    broken.write_text("3\nnot a header\n")
    cfg = panflow.Config()
    with pytest.raises(panflow.ConfigError, match="init.file"):
        cfg["init.kind"] = "file"  # alone: the file is missing
    cfg.update({"init.kind": "file", "init.file": str(broken)})
    assert cfg["init.file"] == str(broken)
    with pytest.raises(panflow.PanflowError, match="broken.xyz"):
        panflow.run(cfg, progress=False)


def test_a_trajectory_reads_back_frame_by_frame(tmp_path):
    cfg = panflow.Config()
    cfg["run.equilibrate"] = 0.2
    cfg["run.duration"] = 0.1
    cfg["output.trajectory_every"] = 0.05
    r = panflow.run(cfg, out=tmp_path / "t", progress=False)
    frames = list(panflow.read_frames(tmp_path / "t/trajectory.xyz"))
    assert len(frames) == r.summary["trajectory_frames"] >= 5
    times = [f.time for f in frames]
    assert times == sorted(times) and times[1] - times[0] == pytest.approx(0.05)
    assert all(f.positions.shape == (2175, 3) and f.ids[-1] == 2174 for f in frames)


def test_the_gil_is_released_while_the_engine_runs():
    ticks = 0
    done = threading.Event()

    def work():
        panflow.run(progress=False)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    # Held, the GIL would starve this thread for the whole run (seconds).
    assert ticks > 200


def test_ctrl_c_stops_a_run_within_a_second_and_it_resumes_to_the_same_hash(tmp_path):
    out = tmp_path / "interrupted"
    script = textwrap.dedent(
        f"""
        import signal, sys, time, panflow
        # A process started with SIGINT ignored (a background job of a shell without job
        # control, as CI may be) inherits that, and Python then installs no handler:
        # install the one a terminal's Ctrl-C meets.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        cfg = panflow.Config()
        cfg["run.checkpoint_every"] = 0.1
        print("go", flush=True)
        try:
            panflow.run(cfg, out={str(out)!r}, progress=False)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(3)
        print("finished", flush=True)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "go"
    # Interrupt once the first checkpoint (0.1 s of the 3 s run) is written: a fixed
    # sleep let a fast machine finish the whole run first.
    deadline = time.monotonic() + 60
    while not (out / "checkpoint.bin").is_file() and time.monotonic() < deadline:
        time.sleep(0.01)
    t0 = time.monotonic()
    child.send_signal(signal.SIGINT)
    rest, _ = child.communicate(timeout=30)
    stopped = time.monotonic() - t0
    assert child.returncode == 3 and "interrupted" in rest, rest
    assert stopped < 1.0, f"took {stopped:.2f} s to stop"
    assert (out / "checkpoint.bin").is_file() and not (out / "summary.json").exists()
    resumed = panflow.resume(out, progress=False)
    cfg = panflow.Config()
    cfg["run.checkpoint_every"] = 0.1
    whole = panflow.run(cfg, progress=False)
    assert resumed.final_state_hash == whole.final_state_hash
    assert resumed.summary["events"] == whole.summary["events"]


# --- sweeps --------------------------------------------------------------------------


def test_a_sweep_returns_its_rows_and_resumes(tmp_path):
    base = panflow.Config()
    base["run.equilibrate"] = 0.3
    base["run.duration"] = 0.2
    rows = panflow.sweep([40, 50], [0], base=base, out=tmp_path / "s")
    # One documented type, whatever else is installed.
    assert isinstance(rows, list) and all(isinstance(r, dict) for r in rows)
    assert [(r["frequency_hz"], r["alpha_deg"]) for r in rows] == [(40.0, 0.0), (50.0, 0.0)]
    assert all(isinstance(r["omega_r"], float) and isinstance(r["state"], str) for r in rows)
    # Every point finished: a rerun runs nothing (no summary is written again) and
    # returns the same table.
    summaries = sorted((tmp_path / "s/points").glob("*/summary.json"))
    written = [p.stat().st_mtime_ns for p in summaries]
    again = panflow.sweep([40, 50], [0], base=base, out=tmp_path / "s")
    assert [p.stat().st_mtime_ns for p in summaries] == written
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]
    assert strip(again) == strip(rows)


def test_a_sweep_with_replicas_gives_their_spread_and_each_run(tmp_path):
    base = panflow.Config()
    base["run.equilibrate"] = 0.3
    base["run.duration"] = 0.2
    rows = panflow.sweep([40], [0], base=base, out=tmp_path / "r", replicas=2)
    assert len(rows) == 1
    row = rows[0]
    assert row["replicas"] == 2.0
    assert row["omega_t_block_stderr"] > 0 and row["omega_t_stderr"] >= 0
    assert row["state_agreement"] in (0.5, 1.0)
    assert isinstance(row["label"], str)
    # Each run's row, replica 0 first; the base config is left as it was.
    runs = (tmp_path / "r/runs.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in runs[1:]] == ["0", "1"]
    assert base["sweep.replicas"] == 1


# --- stepping ------------------------------------------------------------------------


def short() -> panflow.Config:
    cfg = panflow.Config()
    cfg.update({"run.equilibrate": 0.3, "run.duration": 0.2})
    return cfg


def test_stepping_in_pieces_ends_with_the_hash_of_one_run(tmp_path):
    whole = panflow.run(short(), out=tmp_path / "whole", progress=False)
    with panflow.Simulation(short()) as sim:
        assert sim.time == 0.0 and sim.events == 0
        sim.run_until(0.1).run_until(0.1)  # a time already reached does nothing
        assert sim.time == 0.1
        sim.advance(0.15)
        assert sim.time == 0.25 and sim.events > 0 and sim.collisions > 0
        st = sim.state()
        assert st.positions.shape == (2175, 3) and st.time == 0.25 and st.ids[-1] == 2174
        w = sim.omega()
        assert set(w) == {"omega_t", "omega_r"} and all(np.isfinite(list(w.values())))
        sim.run_until(0.4)
        r = sim.finish()
        assert sim.finished and sim.time == pytest.approx(0.5)
    assert r.final_state_hash == whole.final_state_hash
    assert r.summary["events"] == whole.summary["events"]
    assert np.array_equal(r.state.positions, whole.state.positions)


def test_the_arrays_at_the_clock_are_every_particle_brought_to_it(tmp_path):
    # The trajectory's frame at 0.2 s and the simulation held at 0.2 s: the same bits.
    cfg = short()
    cfg["output.trajectory_every"] = 0.1
    panflow.run(cfg, out=tmp_path / "t", progress=False)
    frame = [f for f in panflow.read_frames(tmp_path / "t/trajectory.xyz") if f.time == 0.2][0]
    with panflow.Simulation(short()) as sim:
        sim.run_until(0.2)
        assert np.array_equal(sim.positions(), frame.positions)
        assert np.array_equal(sim.velocities(), frame.velocities)
        assert np.array_equal(sim.spins(), frame.spins)
        a = sim.positions()
        a[0, 0] = 1e9  # a copy: the run is untouched
        assert sim.positions()[0, 0] != 1e9


def test_a_checkpoint_resumes_in_a_new_simulation_to_the_same_end(tmp_path):
    sim = panflow.Simulation(short(), out=tmp_path / "a")
    sim.run_until(0.35)
    folder = sim.checkpoint(tmp_path / "saved")
    assert (Path(folder) / "checkpoint.bin").is_file()
    a = sim.finish()
    b = panflow.Simulation.resume(tmp_path / "saved")
    assert b.time == pytest.approx(0.35)
    assert b.finish().final_state_hash == a.final_state_hash


def test_a_stepped_run_refuses_what_it_cannot_do(tmp_path):
    with panflow.Simulation(short()) as sim:
        with pytest.raises(ValueError, match="not finite"):
            sim.run_until(float("nan"))
        sim.finish()
        with pytest.raises(panflow.PanflowError, match="not running"):
            sim.positions()
    box = panflow.Config.from_file(ROOT / "configs/box.toml")
    box.update({"particles.n": 500, "run.equilibrate": 1.0, "run.duration": 1.0})
    with panflow.Simulation(box) as sim:
        sim.run_until(0.5)
        with pytest.raises(panflow.PanflowError, match="pan"):
            sim.omega()
    with pytest.raises(panflow.PanflowError, match="checkpoint"):
        panflow.Simulation.resume(tmp_path)  # no checkpoint there
