"""Receptance tables: content, default resolution and the file format's integrity checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from curvetrack_core import receptance
from curvetrack_core.direct import DirectRail
from curvetrack_core.table import ReceptanceTable, build_table


def test_matrix_layout_matches_receptance(gb60, gb60_table):
    """Rows/columns [v1, l1, v2, l2]: every entry equals `receptance` for that pair, and the
    matrix is symmetric (reciprocity)."""
    table, _ = gb60_table
    f = table.freqs[::400]
    H = table.H[::400]
    z = table.contacts
    names = ["vertical", "lateral"]
    for j in range(4):
        for i in range(4):
            ref = receptance(
                gb60, f, load=names[j % 2], load_z=z[j // 2], z=z[i // 2], response=names[i % 2]
            )[:, 0]
            assert np.allclose(H[:, i, j], ref, rtol=1e-4, atol=1e-4 * np.abs(ref).max())
    assert np.allclose(table.H, np.swapaxes(table.H, 1, 2))
    assert table.channels == ["vertical_1", "lateral_1", "vertical_2", "lateral_2"]


def test_static_compliance_against_direct_model(gb60, gb60_table):
    """The static compliance (Laplace-axis extrapolation) equals the direct FE model's
    static solution within 0.05 % of the point terms (FE mesh error ~1e-4)."""
    table, _ = gb60_table
    fe = DirectRail(gb60)
    z = table.contacts
    for j, load in enumerate(["vertical", "lateral"] * 2):
        res = fe.receptances(np.array([0.0]), load=load, load_z=[z[j // 2]], z=z)
        col = np.array(
            [res[d][0, 0, i // 2].real for i, d in enumerate(["vertical", "lateral"] * 2)]
        )
        scale = np.sqrt(np.abs(np.diag(table.static)) * abs(table.static[j, j]))
        assert np.all(np.abs(table.static[:, j] - col) <= 5e-4 * scale)
    assert np.all(np.diag(table.static) > 0)


def test_default_grid_resolves_sharpest_peak(gb60, gb60_table):
    """Between the default table points (contact 2 is at mid-span), linear interpolation of
    |H| stays within 1 % of the exact receptance across the sharpest preset peaks: the
    vertical pinned-pinned peak and the lateral/torsional pinned-pinned pair."""
    table, _ = gb60_table
    f = table.freqs
    assert f[0] == 20.0 and f[-1] == pytest.approx(6000.0)
    assert np.isclose(table.contacts[1], gb60.L / 2)
    for k, (load, lo, hi) in enumerate((("vertical", 1050, 1150), ("lateral", 520, 680))):
        band = (f > lo) & (f < hi)
        fine = np.linspace(f[band][0], f[band][-1], 2001)
        Hf = np.abs(
            receptance(gb60, fine, load=load, load_z=gb60.L / 2, z=gb60.L / 2, response=load)[:, 0]
        )
        interp = np.interp(fine, f[band], np.abs(table.H[band, 2 + k, 2 + k]))
        assert np.max(np.abs(interp / Hf - 1)) < 0.01


def test_save_load_round_trip_and_csv(tmp_path, gb60_table):
    table, _ = gb60_table
    path = table.save(tmp_path / "t.npz")
    back = ReceptanceTable.load(path)
    assert np.array_equal(back.H, table.H) and np.array_equal(back.static, table.static)
    assert back.track == table.track and back.fit == table.fit
    csv = table.to_csv(tmp_path / "t.csv")
    lines = csv.read_text().splitlines()
    header = [ln for ln in lines if not ln.startswith("#")][0].split(",")
    assert header[0] == "frequency_Hz" and header[1] == "H_vertical_1__vertical_1_re_m_per_N"
    assert len(header) == 1 + 2 * 16
    assert len([ln for ln in lines if not ln.startswith("#")]) == 2 + table.freqs.size


def _rewrite(path, out, **changes):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["metadata"]))
    for key, value in changes.items():
        if key in arrays and key != "metadata":
            arrays[key] = value
        else:
            meta[key] = value
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(out, **arrays)
    return out


def test_corrupted_or_mismatched_files_raise(tmp_path, gb60_table):
    """Truncation, edited values, a wrong schema or shape each give a clear ValueError."""
    table, _ = gb60_table
    path = table.save(tmp_path / "t.npz")
    raw = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="unreadable or incomplete"):
        ReceptanceTable.load(tmp_path / "trunc.npz")
    H = table.H.copy()
    H[100, 0, 0] *= 1.001
    with pytest.raises(ValueError, match="checksum mismatch"):
        ReceptanceTable.load(_rewrite(path, tmp_path / "edit.npz", H_m_per_N=H))
    with pytest.raises(ValueError, match="schema"):
        ReceptanceTable.load(_rewrite(path, tmp_path / "schema.npz", schema="other/9"))
    with pytest.raises(ValueError, match="do not match"):
        ReceptanceTable.load(_rewrite(path, tmp_path / "shape.npz", contacts_m=np.zeros(3)))
    with pytest.raises(ValueError, match="does not exist"):
        ReceptanceTable.load(tmp_path / "absent.npz")


def test_build_table_rejects_bad_contacts(gb60):
    with pytest.raises(ValueError, match="distinct"):
        build_table(gb60, [0.3, 0.3], freqs=[100.0, 200.0])
    with pytest.raises(ValueError, match="contacts must be finite"):
        build_table(gb60, [np.nan], freqs=[100.0, 200.0])
    with pytest.raises(ValueError, match="increasing"):
        build_table(gb60, [0.3], freqs=[200.0, 100.0])


@pytest.mark.parametrize(
    "args, message",
    [
        ((1.0, 1.7976931348623157e308), "table range spans"),  # overflowed in geomspace
        ((1e-320, 1e5), "table range spans"),  # OverflowError from the point count
        ((float("nan"), 100.0), "table range contains NaN"),
        ((100.0, 10.0), "fmin < fmax"),
        ((10.0, 100.0, 0), "points_per_decade must be an integer from 1"),
    ],
)
def test_default_freqs_refuses_bad_ranges_naming_them(args, message):
    """`default_freqs` refuses ends outside the solver's band and a point density that is
    not a positive integer with a ValueError naming them (the ends beyond it gave numpy's
    overflow warning or an OverflowError), and no warning."""
    import warnings

    from curvetrack_core.table import default_freqs

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=message):
            default_freqs(*args)
