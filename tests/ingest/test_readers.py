import numpy as np
import pytest

from aoa_vs.errors import DataError
from aoa_vs.ingest.mapping import SourceOptions
from aoa_vs.ingest.readers import read_log
from tests.ingest.synth import (
    CHANNELS,
    as_matrix,
    synth_log,
    write_ascii,
    write_channel_folder,
    write_csv,
    write_mat,
)

NAMES = SourceOptions(channel_names=CHANNELS)


@pytest.fixture
def log():
    return synth_log(n=50)


def test_csv_with_header(tmp_path, log):
    raw = read_log(write_csv(tmp_path / "f.csv", log))
    assert raw.names == CHANNELS and raw.format == "csv"
    np.testing.assert_array_equal(raw.data, as_matrix(log))  # repr() round-trips floats


def test_csv_without_header_takes_the_mapping_names(tmp_path, log):
    raw = read_log(write_csv(tmp_path / "f.csv", log, header=False), NAMES)
    assert raw.names == CHANNELS
    np.testing.assert_array_equal(raw.channel("V"), log["V"])
    np.testing.assert_array_equal(raw.channel(6), log["V"])


def test_csv_units_row_and_empty_cell(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("t;a\ns;m/s\n0;1.5\n0.1;\n")
    raw = read_log(p, SourceOptions(delimiter=";"))
    assert raw.header_units == ("s", "m/s")
    assert np.isnan(raw.data[1, 1])


def test_ascii_latin1_with_preamble_names_and_units(tmp_path, log):
    raw = read_log(write_ascii(tmp_path / "f.asc", log, header=True))
    assert raw.names == CHANNELS
    assert raw.header_units[-1] == "°" and raw.header_units[1] == "M/S**2"
    assert raw.preamble == ("Data file: synthetic test flight",)
    np.testing.assert_allclose(raw.data, as_matrix(log), rtol=1e-7)


def test_ascii_without_header(tmp_path, log):
    raw = read_log(write_ascii(tmp_path / "f.txt", log), NAMES)
    np.testing.assert_allclose(raw.channel("ALPHA"), log["ALPHA"], rtol=1e-7)


def test_mat_matrix_and_vectors(tmp_path, log):
    raw = read_log(write_mat(tmp_path / "m.mat", log), NAMES)
    np.testing.assert_array_equal(raw.data, as_matrix(log))
    raw = read_log(write_mat(tmp_path / "v.mat", log, vectors=True))
    assert set(raw.names) == set(CHANNELS)
    np.testing.assert_array_equal(raw.channel("THETA"), log["THETA"])


def test_mat_transposed_matrix(tmp_path, log):
    import scipy.io

    scipy.io.savemat(tmp_path / "t.mat", {"x": as_matrix(log).T})
    np.testing.assert_array_equal(read_log(tmp_path / "t.mat", NAMES).channel("V"), log["V"])


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("f.asc", "1 2 3\n4 5 6\n7 x 9\n", "line 3 is not numeric"),
        ("f.asc", "1 2 3\n4 5\n", "line 2 has 2 values, expected 3"),
        ("f.asc", "a b c\n", "no numeric data lines"),
        ("f.csv", "a,a\n1,2\n", "header names channel 'a' twice"),
        ("f.xyz", "1 2\n", "cannot tell the format"),
        ("f.mat", "not a mat file, just some text" * 8, "not a readable MATLAB"),
        ("f.asc", b"\x00\x01\x02binary", "binary content"),
    ],
)
def test_bad_files(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(DataError, match=message):
        read_log(p)


def test_mat_v73_is_refused_with_advice(tmp_path):
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .".ljust(116, b" ")
    (tmp_path / "h.mat").write_bytes(header + b"\x00" * 8 + b"\x00\x02IM" + b"\x00" * 512)
    with pytest.raises(DataError, match="v7.3 .HDF5. files are not supported"):
        read_log(tmp_path / "h.mat")


def test_channel_count_against_mapping_names(tmp_path):
    p = tmp_path / "f.asc"
    p.write_text("1 2\n3 4\n")
    with pytest.raises(DataError, match="file has 2 columns but the mapping's"):
        read_log(p, NAMES)


def test_missing_channel_suggests_close_names(tmp_path, log):
    raw = read_log(write_csv(tmp_path / "f.csv", log))
    with pytest.raises(DataError, match=r"no channel named 'ALPHAA' \(did you mean ALPHA"):
        raw.channel("ALPHAA")
    with pytest.raises(DataError, match="no channel at position 11"):
        raw.channel(11)


def test_utf8_bom_and_blank_lines(tmp_path):
    p = tmp_path / "excel.csv"
    p.write_bytes(b"\xef\xbb\xbfT,V\n\n0,1.5\n0.5,2.5\n\n")
    raw = read_log(p)
    assert raw.names == ("T", "V")
    np.testing.assert_array_equal(raw.data, [[0.0, 1.5], [0.5, 2.5]])


def test_large_table_reads_fast_and_exactly(tmp_path):
    rng = np.random.default_rng(1)
    x = rng.normal(size=(20000, 12)) * 10.0 ** rng.integers(-6, 6, (20000, 12))
    p = tmp_path / "big.asc"
    p.write_text("\n".join(" ".join(repr(float(v)) for v in row) for row in x) + "\n")
    np.testing.assert_array_equal(read_log(p).data, x)


def test_mat_struct_of_channels_and_scalar_metadata(tmp_path, log):
    import scipy.io

    scipy.io.savemat(tmp_path / "s.mat", {"flight": {c: log[c] for c in CHANNELS}})
    raw = read_log(tmp_path / "s.mat")
    assert set(raw.names) == set(CHANNELS)
    np.testing.assert_array_equal(raw.channel("V"), log["V"])
    scipy.io.savemat(tmp_path / "s2.mat", {"flight": {c: log[c] for c in CHANNELS},
                                           "fs": 25.0, "note": "test"})
    raw = read_log(tmp_path / "s2.mat")
    np.testing.assert_array_equal(raw.channel("flight.ALPHA"), log["ALPHA"])
    raw = read_log(tmp_path / "s2.mat", SourceOptions(variable="flight"))
    np.testing.assert_array_equal(raw.channel("ALPHA"), log["ALPHA"])


# -- channel folders (one file per channel) -----------------------------------------------------

def test_channel_folder_names_are_file_names_with_any_extension(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", log)
    (folder / "V.txt").rename(folder / "V.csv")
    (folder / "H.txt").rename(folder / "H")
    raw = read_log(folder)
    assert raw.format == "channels" and set(raw.names) == set(CHANNELS)
    for name in CHANNELS:
        np.testing.assert_array_equal(raw.channel(name), log[name])
    assert raw.notes == ()


def test_identical_duplicate_is_read_once_and_noted(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", log)
    (folder / "DE").write_bytes((folder / "DE.txt").read_bytes())
    raw = read_log(folder)
    assert raw.names.count("DE") == 1
    np.testing.assert_array_equal(raw.channel("DE"), log["DE"])
    assert raw.notes == ("DE.txt repeats DE (identical values, read once)",)


def test_different_duplicates_are_an_error_naming_both(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", log)
    (folder / "DE").write_text("\n".join(str(v + 1.0) for v in log["DE"]))
    with pytest.raises(DataError, match="DE and DE.txt are both channel 'DE' with different "
                                        "values; list the wrong one in source.ignore"):
        read_log(folder)
    raw = read_log(folder, SourceOptions(ignore=("DE",)))  # the documented way out
    np.testing.assert_array_equal(raw.channel("DE"), log["DE"])
    assert raw.notes == ("skipped DE",)


def test_a_file_that_is_not_a_channel_is_an_error_unless_ignored(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", log)
    (folder / "README.md").write_text("Flight 7, 12 March\n")
    (folder / ".DS_Store").write_bytes(b"\x00\x01")  # hidden files are never channels
    with pytest.raises(DataError, match=r"README.md: line 1 is not numeric.*one value per line; "
                                        "list it in source.ignore"):
        read_log(folder)
    raw = read_log(folder, SourceOptions(ignore=("*.md",)))
    assert "README" not in raw.names and raw.notes == ("skipped .DS_Store, README.md",)
    (folder / "pair.txt").write_text("1 2\n3 4\n")
    with pytest.raises(DataError, match=r"pair.txt: line 1 has 2 values, expected 1"):
        read_log(folder, SourceOptions(ignore=("*.md",)))


def test_channels_of_another_length_and_sub_folders_are_errors(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", log)
    (folder / "V.txt").write_text("\n".join(str(v) for v in log["V"][:-1]))
    with pytest.raises(DataError, match=r"differ in length: V.txt \(49\) against 50 samples"):
        read_log(folder)
    (folder / "V.txt").unlink()
    (folder / "old").mkdir()
    with pytest.raises(DataError, match="old: a folder inside the channel folder"):
        read_log(folder)
    with pytest.raises(DataError, match="no channel files"):
        read_log(write_channel_folder(tmp_path / "empty", {}))


def test_channel_names_match_by_case_only_where_that_is_unique(tmp_path, log):
    folder = write_channel_folder(tmp_path / "flight", {"GPS_long": log["V"], "Gps_lat": log["H"]})
    raw = read_log(folder)
    np.testing.assert_array_equal(raw.channel("Gps_long"), log["V"])
    assert raw.name_of("Gps_long") == "GPS_long" and raw.name_of("Gps_lat") == "Gps_lat"
    (folder / "GPS_lat.txt").write_text((folder / "Gps_lat.txt").read_text())
    raw = read_log(folder)
    assert raw.has("Gps_lat")  # the exact name wins
    with pytest.raises(DataError, match="channel 'gps_lat' matches GPS_lat, Gps_lat but none "
                                        "exactly"):
        raw.channel("gps_lat")


def test_a_file_where_a_folder_is_expected(tmp_path, log):
    f = write_csv(tmp_path / "f.csv", log)
    with pytest.raises(DataError, match="source.format 'channels' needs a folder"):
        read_log(f, SourceOptions(format="channels"))
    with pytest.raises(DataError, match="no such file or folder"):
        read_log(tmp_path / "absent")
