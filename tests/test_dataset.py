import numpy as np
import pyarrow as pa
import pytest

from aoa_vs import dataset
from aoa_vs.errors import DataError

from .conftest import make_frame, make_meta


def test_round_trip_keeps_data_and_metadata(tmp_path, frame, meta):
    path = dataset.flight_path(tmp_path, "landing", "estimation", "f0000")
    dataset.write_flight(path, frame, meta)
    flight = dataset.read_flight(path)
    assert flight.meta == meta
    np.testing.assert_array_equal(flight.data.to_numpy(), frame.to_numpy())
    assert dataset.list_flight_files(tmp_path, "landing") == [path]
    assert dataset.regimes_present(tmp_path) == ["landing"]


def test_same_flight_gives_same_bytes(tmp_path, frame, meta):
    a = dataset.write_flight(tmp_path / "a.parquet", frame, meta)
    b = dataset.write_flight(tmp_path / "b.parquet", frame, meta)
    assert a.read_bytes() == b.read_bytes()


def test_one_block_frame_gives_the_arrays_of_the_column_by_column_path(frame):
    # write_flight takes the columns of a single-dtype frame as views of its block, a frame
    # with another dtype among them column by column: the arrays (so the bytes) are the same.
    mixed = frame.assign(gear_norm=np.ones(len(frame), dtype=np.int64))
    assert len(set(frame.dtypes)) == 1 and len(set(mixed.dtypes)) == 2
    for df in (frame, mixed):
        fast = dataset._arrow_columns(df)
        slow = [pa.array(df.iloc[:, i], from_pandas=True) for i in range(df.shape[1])]
        assert all(x.type == y.type and x.equals(y) for x, y in zip(fast, slow, strict=True))


def test_units_come_from_column_names():
    assert dataset.unit_of("qbar_psf") == "lbf/ft^2"
    assert dataset.unit_of("alpha_true_deg") == "deg"
    with pytest.raises(DataError, match="no unit suffix"):
        dataset.unit_of("alpha")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda df: df.drop(columns=["az_g"]), "missing column"),
        (lambda df: df.assign(az_g=np.where(df.index == 5, np.nan, df.az_g)), "NaN"),
        (lambda df: df.assign(time_s=df.time_s[::-1].to_numpy()), "strictly increasing"),
        (lambda df: df.assign(alpha=0.0), "no unit suffix"),
        (lambda df: df.drop(index=[50, 51]).reset_index(drop=True), "gap"),
    ],
)
def test_bad_frames_are_refused_and_nothing_is_written(tmp_path, frame, meta, mutate, message):
    path = tmp_path / "bad.parquet"
    with pytest.raises(DataError, match=message):
        dataset.write_flight(path, mutate(frame), meta)
    assert list(tmp_path.iterdir()) == []


def test_corrupt_and_missing_files_name_the_file(tmp_path):
    bad = tmp_path / "x.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(DataError, match=r"x\.parquet: not a readable Parquet"):
        dataset.read_flight(bad)
    with pytest.raises(DataError, match="no such file"):
        dataset.read_flight(tmp_path / "missing.parquet")


def test_column_subset_and_missing_column(tmp_path, meta):
    path = dataset.write_flight(tmp_path / "f.parquet", make_frame(), meta)
    flight = dataset.read_flight(path, ["az_g"])
    assert list(flight.data.columns) == ["time_s", "az_g"]
    with pytest.raises(DataError, match="missing column.*beta_deg"):
        dataset.read_flight(path, ["beta_deg"])


def test_unknown_regime_is_refused(tmp_path):
    with pytest.raises(DataError, match="unknown regime 'cruise'"):
        dataset.list_flight_files(tmp_path, "cruise")


def test_other_schema_version_is_refused(tmp_path, frame):
    meta = make_meta()
    object.__setattr__(meta, "schema_version", 99)
    path = dataset.write_flight(tmp_path / "f.parquet", frame, meta)
    with pytest.raises(DataError, match="schema version 99"):
        dataset.read_flight(path)


def test_read_columns_gives_the_arrays_read_flight_gives(tmp_path, frame, meta):
    df = frame.assign(gear_norm=(frame.index % 3 == 0), n_norm=frame.index.to_numpy(np.int32))
    path = dataset.write_flight(tmp_path / "f.parquet", df, meta, required=["time_s"])
    cols = ["az_g", "gear_norm", "n_norm"]
    got_meta, arrays = dataset.read_columns(path, cols)
    assert got_meta == meta and list(arrays) == ["time_s", *cols]
    want = dataset.read_flight(path, cols, required=["time_s"]).data
    for c in arrays:
        assert arrays[c].dtype == np.float64
        np.testing.assert_array_equal(arrays[c], want[c].to_numpy(dtype=float))
    with pytest.raises(DataError, match="f.parquet: missing column.*beta_deg"):
        dataset.read_columns(path, ["az_g", "beta_deg"])


def test_read_columns_applies_the_contract_checks_and_needs_no_pandas(tmp_path, frame, meta):
    import subprocess
    import sys

    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame.assign(az_g=frame.az_g.where(frame.index != 7)))
    table = table.replace_schema_metadata({dataset.METADATA_KEY: meta.to_json({})})
    pq.write_table(table, tmp_path / "null.parquet")  # a null (not NaN) in az_g
    with pytest.raises(DataError, match="null.parquet: column 'az_g' has 1 NaN/inf value"):
        dataset.read_columns(tmp_path / "null.parquet", ["az_g"])
    path = dataset.write_flight(tmp_path / "ok.parquet", frame, meta)
    code = ("import sys; from aoa_vs.dataset import read_columns; "
            f"read_columns({str(path)!r}, ['az_g']); print('pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("tensor", [True, False])
@pytest.mark.parametrize("columns", [None, ["qbar_psf", "az_g"]])
def test_read_flight_builds_the_frame_to_pandas_builds(tmp_path, frame, meta, monkeypatch,
                                                        tensor, columns):
    # An all-float64 file's frame is built from one block, not by to_pandas: the same frame
    # (values bit for bit, dtypes, index, column index, block layout), with or without
    # Arrow's tensor (pyarrow < 16).
    import pandas as pd
    import pyarrow.parquet as pq

    monkeypatch.setattr(dataset, "_ARROW_TENSOR", tensor and dataset._ARROW_TENSOR)
    path = dataset.write_flight(tmp_path / "f.parquet", frame.assign(beta_deg=-0.0), meta)
    cols = None if columns is None else ["time_s", *columns]
    want = pq.read_table(path, columns=cols).to_pandas()
    got = dataset.read_flight(path, columns).data
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert got.columns.dtype == want.columns.dtype and type(got.index) is type(want.index)
    assert got.to_numpy().tobytes("A") == want.to_numpy().tobytes("A")
    assert [b.values.flags.c_contiguous for b in got._mgr.blocks] == [True]
    assert len(want._mgr.blocks) == 1 and got.to_numpy().flags.f_contiguous


def test_a_null_or_a_repeated_name_is_refused_as_before(tmp_path, frame, meta):
    import pyarrow.parquet as pq

    table = pa.Table.from_arrays(
        [pa.array(frame[c].where(frame.index != 7) if c == "az_g" else frame[c],
                  from_pandas=True) for c in frame.columns], names=list(frame.columns),
        metadata={dataset.METADATA_KEY: meta.to_json({})})
    pq.write_table(table, tmp_path / "null.parquet")  # a null (not NaN) in az_g
    with pytest.raises(DataError, match=r"null.parquet: column 'az_g' has 1 NaN/inf value\(s\), "
                                        r"first at time_s=np.float64\(0.14\)$"):
        dataset.read_flight(tmp_path / "null.parquet")
    repeated = table.append_column("az_g", table.column("az_g"))
    pq.write_table(repeated, tmp_path / "rep.parquet")
    with pytest.raises(DataError, match=r"rep.parquet: cannot read Parquet \(Multiple matches"):
        dataset.read_flight(tmp_path / "rep.parquet")
