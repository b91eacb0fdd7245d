"""Public API input checks and the command-line interface."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from curvetrack.cli import main
from curvetrack_core import centroid_response, mobility, receptance


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(freqs=[-10.0]), "freqs spans .* allowed: 0.001 to 1e\\+06 Hz"),
        (dict(freqs=[0.0, 10.0]), "freqs spans"),
        (dict(freqs=[np.nan]), "NaN"),
        (dict(freqs=[]), "non-empty"),
        (dict(load="axial"), "load must be one of"),
        (dict(response="up"), "response must be one of"),
        (dict(z=[np.inf]), "z must be finite"),
        (dict(load_z=np.nan), "load_z must be finite"),
        # Positions far beyond any transfer of interest: near 1e20 m the cell counts
        # overflowed and the error blamed the track's parameters (found by the property
        # test with load_z = 2.9e25 m).
        (dict(load_z=2.9e25), "load_z must be within ±1e\\+06 m"),
        (dict(z=[0.0, -1.5e6]), "z must be within ±1e\\+06 m .* got -1.5e\\+06 m"),
        (dict(n_harmonics=0), "n_harmonics"),
        (dict(rtol=0.5), "rtol"),
        (dict(method="residues"), "method must be one of"),
        (dict(method="floquet", n_harmonics=4), "n_harmonics .* method='quadrature'"),
    ],
)
def test_receptance_rejects_bad_input(gb60, kwargs, message):
    args = dict(freqs=[100.0], load="vertical", load_z=0.3, z=0.3, response="vertical")
    args.update(kwargs)
    freqs = args.pop("freqs")
    with pytest.raises(ValueError, match=message):
        receptance(gb60, freqs, **args)


def test_shapes_units_and_mobility(gb60):
    """(F, Z) output; mobility is iω·H; the lower-level result carries all six DOFs and its
    rail-head combination reproduces the receptance (u_A = u_y − b φ_z, b = 0 here)."""
    f = np.array([50.0, 500.0, 1500.0])
    z = np.array([0.3, 0.0, -1.5, 7.7])
    H = receptance(gb60, f, load="vertical", load_z=0.3, z=z, response="vertical")
    assert H.shape == (3, 4)
    Y = mobility(gb60, f, load="vertical", load_z=0.3, z=z, response="vertical")
    assert np.allclose(Y, 2j * np.pi * f[:, None] * H)
    c = centroid_response(gb60, f, load="vertical", load_z=0.3, z=z)
    assert np.allclose(c.uy, H, rtol=1e-4)
    assert np.all(c.ux == 0) and np.all(c.uz == 0)  # vertical load: no in-plane motion
    Hl = receptance(gb60, f, load="vertical", load_z=0.3, z=z, response="lateral")
    assert np.allclose(-gb60.h1 * c.phiz, Hl, rtol=1e-4)


def test_periodicity_of_the_track(gb60):
    """Moving load and response by whole spans leaves the receptance unchanged."""
    f = np.array([80.0, 640.0, 2500.0])
    L = gb60.L
    a = receptance(gb60, f, load="lateral", load_z=0.1, z=[0.1, 0.5], response="lateral")
    b = receptance(
        gb60,
        f,
        load="lateral",
        load_z=0.1 + 3 * L,
        z=[0.1 + 3 * L, 0.5 + 3 * L],
        response="lateral",
    )
    assert np.allclose(a, b, rtol=1e-4)


def test_cli_receptance_csv(tmp_path):
    out = tmp_path / "r.csv"
    code = main(["receptance", "--set", "R=20", "--n", "20", "-o", str(out), "--plot"])
    assert code == 0
    text = out.read_text().splitlines()
    assert any(line.startswith("# track: R = 20.0") for line in text)
    header = [line for line in text if not line.startswith("#")][0]
    assert header == "frequency_Hz,re_m_per_N,im_m_per_N,abs_m_per_N"
    rows = [line for line in text if not line.startswith("#")][1:]
    data = np.array([[float(v) for v in row.split(",")] for row in rows])
    assert data.shape == (20, 4)
    assert np.allclose(data[:, 3], np.hypot(data[:, 1], data[:, 2]), rtol=1e-8)
    assert out.with_suffix(".png").exists()
    # The κ quadrature (--method quadrature) gives the same spectrum to its tolerance
    # (rtol 1e-5 between doublings; tests/test_convergence.py).
    quad = tmp_path / "q.csv"
    assert main(["receptance", "--set", "R=20", "--n", "20", "--method", "quadrature",
                 "-o", str(quad)]) == 0  # fmt: skip
    rows = [ln for ln in quad.read_text().splitlines() if not ln.startswith("#")][1:]
    q = np.array([[float(v) for v in row.split(",")] for row in rows])
    assert np.allclose(q[:, 1:3], data[:, 1:3], rtol=0, atol=1e-5 * np.abs(data[:, 3]).max())


def test_cli_decay_and_track_file(tmp_path, gb60):
    track = tmp_path / "t.toml"
    gb60.replace(R=50.0).save(track)
    out = tmp_path / "d.csv"
    assert (
        main(["decay", "--track", str(track), "--fmin", "400", "--fmax", "1000", "-o", str(out)])
        == 0
    )
    lines = [ln for ln in out.read_text().splitlines() if not ln.startswith("#")]
    assert lines[0] == "band_centre_Hz,decay_rate_dB_per_m" and len(lines) == 6  # 5 bands


@pytest.mark.parametrize(
    "argv, message",
    [
        (["receptance", "--preset", "nope"], "unknown preset 'nope'"),
        (["receptance", "--set", "stiffness=3"], "unknown Track field 'stiffness'"),
        (["receptance", "--fmin", "-5"], "frequency range"),
        (["receptance", "--fmin", "500", "--fmax", "100"], "frequency range"),
        (["receptance", "--set", "R=-3"], "Track.R"),
        (["receptance", "--set", "R=1e400"], "overflows a float"),
        (["decay", "--fmin", "0", "--fmax", "7000"], "band range"),
    ],
)
def test_cli_bad_input_one_line_message(argv, message, tmp_path):
    """Bad input exits with status 2 and one line on stderr naming the problem (R = 1e400
    used to become a straight track)."""
    proc = subprocess.run(
        [sys.executable, "-m", "curvetrack", *argv, "-o", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["receptance", "--n", "20000000"], "--n must be an integer from 2 to 200000"),
        (["moving", "--n-freq", "300000000"], "--n-freq must be an integer from 8 to 1048576"),
        (["moving", "--n-time", "-3"], "--n-time must be an integer from 2 to 1000000"),
        (["moving", "--n-time", "2.5"], "--n-time must be an integer"),
    ],
)
def test_cli_sizes_are_bounded_before_allocation(argv, message, tmp_path):
    """Sizes are refused by the argument parser, before anything is allocated (2e7
    frequencies and 3e8 spectrum points used to end in MemoryError tracebacks, a negative
    history length in numpy's message without the option): exit status 2, the usage, and
    a last line naming the option and its range."""
    proc = subprocess.run(
        [sys.executable, "-m", "curvetrack", *argv, "-o", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert message in proc.stderr.strip().splitlines()[-1]
    assert "Traceback" not in proc.stderr


def test_cli_moving_writes_spectrum_and_history(tmp_path):
    out = tmp_path / "mv"
    code = main(
        [
            "moving",
            "--speed",
            "80km/h",
            "--f-load",
            "300",
            "--n-freq",
            "1024",
            "--n-time",
            "101",
            "-o",
            str(out),
        ]
    )
    assert code == 0
    spec = [ln for ln in (out / "spectrum.csv").read_text().splitlines() if ln[0] != "#"]
    hist = [ln for ln in (out / "history.csv").read_text().splitlines() if ln[0] != "#"]
    assert spec[0].startswith("frequency_Hz,re_m_s_per_N") and len(spec) == 1025
    assert hist[0].startswith("time_s,displacement_m_per_N") and len(hist) == 102


@pytest.mark.parametrize("speed", ["0", "-3km/h", "fast", "nan"])
def test_cli_moving_bad_speed(speed, tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "curvetrack",
            "moving",
            "--speed",
            speed,
            "-o",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "speed" in proc.stderr
