"""Identification logs: round trips through CSV, NPZ and MAT, and validation errors naming row and column."""

import logging

import numpy as np
import pytest
import scipy.io

from workbench.core.tolerances import EXACT_ABS, EXACT_REL
from workbench.identification.log_format import (
    IdentificationLog,
    LogFormatError,
    log_from_arrays,
    log_from_signals,
    read_log,
    write_log,
)
from workbench.model.quaternion import quat_exp


def make_columns(rng: np.random.Generator, n: int = 50) -> dict[str, np.ndarray]:
    t = np.arange(n) / 500.0
    q = np.array([quat_exp(v) for v in rng.normal(0, 1e-3, (n, 3))])
    cols = {"t": t, "x": rng.normal(0, 1e-3, n), "y": rng.normal(0, 1e-3, n), "z": rng.normal(0, 1e-3, n)}
    cols.update({c: q[:, j] for j, c in enumerate(("qw", "qx", "qy", "qz"))})
    w = rng.normal(0, 1, (n, 6))
    cols.update({c: w[:, j] for j, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})
    return cols


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_round_trip_is_exact(tmp_path, rng, suffix):
    log = log_from_arrays(make_columns(rng), source="test")
    path = write_log(tmp_path / f"run{suffix}", log)
    back = read_log(path)
    assert isinstance(back, IdentificationLog)
    for name in ("t", "position", "attitude", "wrench"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.n_samples == 50
    assert back.rate_hz == pytest.approx(500.0)
    assert back.currents is None


def test_csv_with_comments_and_any_column_order(tmp_path, rng):
    cols = make_columns(rng, 10)
    names = sorted(cols)
    arr = np.column_stack([cols[c] for c in names])
    path = tmp_path / "rig.csv"
    with path.open("w") as fh:
        fh.write("# logged on the rig\n" + ",".join(names) + "\n")
        np.savetxt(fh, arr, fmt="%.17g", delimiter=",")
    log = read_log(path)
    np.testing.assert_array_equal(log.wrench[:, 0], cols["fx"])


def test_matlab_row_vectors(tmp_path, rng):
    cols = make_columns(rng, 20)
    path = tmp_path / "rig.mat"
    scipy.io.savemat(path, {k: v.reshape(1, -1) for k, v in cols.items()})
    np.testing.assert_array_equal(read_log(path).t, cols["t"])


def test_missing_column_lists_expected(rng):
    cols = make_columns(rng)
    del cols["qz"]
    with pytest.raises(LogFormatError, match=r"missing column\(s\) qz; expected columns: t, x, y, z"):
        log_from_arrays(cols, source="f.csv")


def test_unknown_column_is_named(rng):
    cols = make_columns(rng)
    cols["temperature"] = cols["t"]
    with pytest.raises(LogFormatError, match=r"f.csv: unknown column\(s\) temperature; expected columns"):
        log_from_arrays(cols, source="f.csv")


def test_wrench_and_currents_together_rejected(rng):
    cols = make_columns(rng)
    cols["i1"] = cols["t"]
    with pytest.raises(LogFormatError, match="either the wrench"):
        log_from_arrays(cols, source="f.csv")


def test_nan_names_file_row_line_and_column(tmp_path, rng):
    log = log_from_arrays(make_columns(rng), source="test")
    path = write_log(tmp_path / "run.csv", log)
    lines = path.read_text().splitlines()
    fields = lines[8].split(",")  # data row 8
    fields[9] = "nan"  # column fy (t,x,y,z,qw,qx,qy,qz,fx,fy,...)
    lines[8] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        LogFormatError, match=r"run.csv: row 8 \(line 9\), column fy: value nan is not finite"
    ):
        read_log(path)


def test_non_numeric_cell(tmp_path, rng):
    log = log_from_arrays(make_columns(rng), source="test")
    path = write_log(tmp_path / "run.csv", log)
    text = path.read_text().splitlines()
    text[3] = "oops," + text[3].split(",", 1)[1]
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(LogFormatError, match=r"row 3 \(line 4\), column t: 'oops' is not a number"):
        read_log(path)


def test_infinite_in_npz_names_row(tmp_path, rng):
    cols = make_columns(rng)
    cols["z"][4] = np.inf
    path = tmp_path / "run.npz"
    np.savez(path, **cols)
    with pytest.raises(LogFormatError, match=r"row 5, column z: value inf is not finite"):
        read_log(path)


def test_non_monotone_time(rng):
    cols = make_columns(rng)
    cols["t"][7] = cols["t"][6]
    with pytest.raises(LogFormatError, match=r"row 8, column t: time .* does not increase"):
        log_from_arrays(cols, source="f")


def test_irregular_sampling(rng):
    cols = make_columns(rng)
    cols["t"][20:] += 0.0005
    with pytest.raises(
        LogFormatError, match=r"row 21, column t: sampling interval .* differs from the median"
    ):
        log_from_arrays(cols, source="f")


def test_small_jitter_accepted(rng):
    cols = make_columns(rng)
    cols["t"] = cols["t"] + rng.uniform(-1e-7, 1e-7, cols["t"].size)  # 1e-7 s against 2 ms: 5e-5 relative
    log_from_arrays(cols, source="f")


def test_quaternion_far_from_unit_rejected(rng):
    cols = make_columns(rng)
    cols["qw"][11] = 1.5
    with pytest.raises(LogFormatError, match=r"row 12, columns qw, qx, qy, qz: quaternion norm 1.5"):
        log_from_arrays(cols, source="f")


def test_quaternion_drift_renormalised_and_counted(rng, caplog):
    cols = make_columns(rng)
    for c in ("qw", "qx", "qy", "qz"):
        cols[c][:3] *= 1.01
    cols["qw"][3] *= 1 + 1e-5  # below the drift tolerance: renormalised, not counted
    with caplog.at_level(logging.WARNING):
        log = log_from_arrays(cols, source="f")
    assert log.n_renormalised == 3
    assert log.max_norm_deviation == pytest.approx(0.01, rel=1e-6)
    np.testing.assert_allclose(np.linalg.norm(log.attitude, axis=1), 1.0, rtol=0, atol=1e-15)
    assert "3 quaternions" in caplog.text


def test_currents_mapped_through_actuation(rng):
    cols = make_columns(rng)
    for j, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
        cols[f"i{j + 1}"] = cols.pop(c)
    B = rng.normal(size=(6, 6))

    class Linear:
        def wrench(self, currents):
            return B @ np.asarray(currents)

    log = log_from_arrays(cols, source="f", actuation=Linear())
    currents = np.column_stack([cols[f"i{j}"] for j in range(1, 7)])
    np.testing.assert_allclose(log.wrench, currents @ B.T, rtol=EXACT_REL, atol=EXACT_ABS)
    np.testing.assert_array_equal(log.currents, currents)


def test_unsupported_suffix_and_missing_file(tmp_path):
    with pytest.raises(LogFormatError, match="file not found"):
        read_log(tmp_path / "none.csv")
    p = tmp_path / "run.txt"
    p.write_text("t\n")
    with pytest.raises(LogFormatError, match=r"unsupported log type '.txt'"):
        read_log(p)


def test_from_simulation_signals(rng):
    cols = make_columns(rng)
    signals = {
        "t": cols["t"],
        "position_measured": np.column_stack([cols[c] for c in "xyz"]),
        "attitude_measured": np.column_stack([cols[c] for c in ("qw", "qx", "qy", "qz")]),
        "wrench_applied": np.column_stack([cols[c] for c in ("fx", "fy", "fz", "tx", "ty", "tz")]),
    }
    log = log_from_signals(signals)
    np.testing.assert_array_equal(log.position[:, 2], cols["z"])
    with pytest.raises(LogFormatError, match="lack wrench_applied"):
        log_from_signals({k: v for k, v in signals.items() if k != "wrench_applied"})
