from pathlib import Path

import numpy as np
import pytest

from aoa_vs import dataset
from aoa_vs.errors import ConfigError, DataError
from aoa_vs.ingest.importer import import_logs
from aoa_vs.ingest.units import KT_MPS, convert
from tests.ingest.synth import (
    FOLDER_MAPPING_TOML,
    synth_log,
    write_ascii,
    write_channel_folder,
    write_csv,
    write_mapping,
    write_mat,
)


@pytest.fixture
def mapping(tmp_path):
    return write_mapping(tmp_path / "synth.toml")


def flights_in(out):
    return [p.name for p in dataset.list_flight_files(out)] if out.exists() else []


@pytest.mark.parametrize("writer", ["csv", "ascii", "mat"])
def test_each_format_gives_contract_columns_in_contract_units(tmp_path, mapping, writer):
    log = synth_log()
    src = {"csv": lambda: write_csv(tmp_path / "f1.csv", log),
           "ascii": lambda: write_ascii(tmp_path / "f1.asc", log, header=True),
           "mat": lambda: write_mat(tmp_path / "f1.mat", log)}[writer]()
    out = tmp_path / "data"
    (res,) = import_logs([src], mapping, out, "clean", "estimation")
    assert res.status == "written" and res.n_samples == 500 and res.sample_rate_hz == 25.0
    f = dataset.read_flight(res.path)
    d = f.data
    assert list(d.columns[:10]) == list(dataset.REQUIRED_COLUMNS)
    rtol = 1e-6 if writer == "ascii" else 1e-12  # the ASCII writer keeps 8 digits
    np.testing.assert_allclose(d["az_g"], -log["AZ"] / 9.80665, rtol=rtol)
    np.testing.assert_allclose(d["tas_kt"], log["V"] / KT_MPS, rtol=rtol)
    np.testing.assert_allclose(d["qbar_psf"], 0.5 * log["RHO"] * log["V"] ** 2 / 47.88025898,
                               rtol=max(rtol, 1e-9))
    np.testing.assert_allclose(d["altitude_ft"], log["H"] / 0.3048, rtol=rtol)
    np.testing.assert_array_equal(d["alpha_true_deg"], d["alpha_vane_deg"])
    np.testing.assert_allclose(d["time_s"], np.arange(500) / 25.0, atol=1e-12)
    m = f.meta
    assert (m.flight_id, m.regime, m.split, m.sample_rate_hz) == ("f1", "clean", "estimation",
                                                                  25.0)
    assert m.aircraft == "synthetic"
    assert m.extra["source_file"] == src.name and len(m.extra["source_sha256"]) == 64
    assert m.extra["columns"]["qbar_psf"] == {"from": "0.5 * RHO * V**2", "kind": "expr",
                                              "unit_from": "Pa", "unit_to": "lbf/ft^2"}
    assert m.extra["columns"]["tas_kt"]["unit_from"] == "m/s"
    man = dataset.read_manifest(out)
    assert man["flight_id"].tolist() == ["f1"] and man["sample_rate_hz"].tolist() == [25.0]


def test_the_sample_rate_comes_from_the_data(tmp_path, mapping):
    src = write_csv(tmp_path / "f40.csv", synth_log(n=400, rate_hz=40.0))
    (res,) = import_logs([src], mapping, tmp_path / "d", "landing", "validation")
    assert dataset.read_meta(res.path).sample_rate_hz == 40.0


def test_same_inputs_same_bytes_and_rerun_is_unchanged(tmp_path, mapping):
    src = write_mat(tmp_path / "f1.mat", synth_log())
    a = import_logs([src], mapping, tmp_path / "a", "clean", "estimation")[0]
    b = import_logs([src], mapping, tmp_path / "b", "clean", "estimation")[0]
    assert a.path.read_bytes() == b.path.read_bytes()
    manifest = dataset.MANIFEST_NAME
    assert (tmp_path / "a" / manifest).read_bytes() == (tmp_path / "b" / manifest).read_bytes()
    again = import_logs([src], mapping, tmp_path / "a", "clean", "estimation")[0]
    assert again.status == "unchanged"


def test_existing_flight_with_other_content_needs_overwrite(tmp_path, mapping):
    out = tmp_path / "d"
    src = write_csv(tmp_path / "f1.csv", synth_log(seed=0))
    first = import_logs([src], mapping, out, "clean", "estimation")[0]
    before = first.path.read_bytes()
    write_csv(src, synth_log(seed=1))
    with pytest.raises(DataError, match="f1.parquet: exists with other content .*--overwrite"):
        import_logs([src], mapping, out, "clean", "estimation")
    assert first.path.read_bytes() == before
    res = import_logs([src], mapping, out, "clean", "estimation", overwrite=True)[0]
    assert res.status == "replaced" and res.path.read_bytes() != before


def test_one_bad_source_writes_nothing(tmp_path, mapping):
    good = write_csv(tmp_path / "good.csv", synth_log())
    log = synth_log()
    log["DE"][37] = np.nan
    bad = write_csv(tmp_path / "bad.csv", log)
    out = tmp_path / "d"
    with pytest.raises(DataError, match=r"bad.csv: column 'elevator_deg' \(from DE in deg\) has 1 "
                                        r"NaN/inf value\(s\), first at time 1.48 s"):
        import_logs([good, bad], mapping, out, "clean", "estimation")
    assert flights_in(out) == [] and not (out / dataset.MANIFEST_NAME).exists()


def test_missing_channel_names_the_column(tmp_path, mapping):
    log = synth_log()
    log["RHO"] = log.pop("RHO")
    p = tmp_path / "f.csv"
    p.write_text(write_csv(tmp_path / "x.csv", log).read_text().replace("RHO", "DENS", 1))
    with pytest.raises(DataError, match=r"f.csv: no channel named 'RHO' .*needed for column "
                                        r"'qbar_psf'"):
        import_logs([p], mapping, tmp_path / "d", "clean", "estimation")


def test_unit_mistake_in_the_mapping_is_caught(tmp_path):
    mapping = write_mapping(tmp_path / "m.toml")
    mapping.write_text(mapping.read_text().replace('expr = "-AZ", unit = "m/s^2"',
                                                   'expr = "-AZ", unit = "g"'))
    src = write_csv(tmp_path / "f.csv", synth_log())
    with pytest.raises(DataError, match=r"f.csv: column 'az_g' \(from -AZ in g\) has median"):
        import_logs([src], mapping, tmp_path / "d", "clean", "estimation")


def test_gap_is_an_error_or_a_split(tmp_path, mapping):
    log = synth_log(n=400)
    log["T"][200:] += 10.0
    src = write_csv(tmp_path / "g.csv", log)
    with pytest.raises(DataError, match=r"g.csv: time gap of 10.04 s after 7.96 s .*split_at_gaps"):
        import_logs([src], mapping, tmp_path / "d", "clean", "estimation")
    res = import_logs([src], mapping, tmp_path / "d", "clean", "estimation", split_at_gaps=True)
    assert [(r.flight_id, r.n_samples) for r in res] == [("g_part1", 200), ("g_part2", 200)]
    part2 = dataset.read_flight(res[1].path)
    assert part2.data["time_s"].iloc[0] == pytest.approx(18.0)
    assert part2.meta.extra["part"] == [2, 2]


def test_irregular_sampling_needs_resampling(tmp_path, mapping):
    log = synth_log(n=500, rate_hz=50.0)
    log["T"] = log["T"] + np.tile([0.0, 0.004], 250)  # 20 % jitter
    src = write_csv(tmp_path / "j.csv", log)
    with pytest.raises(DataError, match="irregular time step .*--resample-hz"):
        import_logs([src], mapping, tmp_path / "d", "clean", "estimation")
    (res,) = import_logs([src], mapping, tmp_path / "d", "clean", "estimation", resample_hz=25.0)
    f = dataset.read_flight(res.path)
    assert f.meta.sample_rate_hz == 25.0 and len(f) == 250
    assert f.meta.extra["resampled"]["anti_alias"].startswith("butterworth")
    # slow signals survive the anti-alias filter and interpolation
    v = np.interp(f.data["time_s"], log["T"], log["V"]) / KT_MPS
    np.testing.assert_allclose(f.data["tas_kt"], v, atol=1e-3)


def test_small_jitter_is_snapped_to_the_grid(tmp_path, mapping):
    log = synth_log()
    log["T"] = log["T"] + 1e-4 * np.sin(np.arange(500))
    (res,) = import_logs([write_csv(tmp_path / "s.csv", log)], mapping, tmp_path / "d",
                         "clean", "structure")
    f = dataset.read_flight(res.path)
    np.testing.assert_allclose(np.diff(f.data["time_s"]), 0.04, atol=1e-12)
    assert 0.5e-4 < f.meta.extra["time_jitter_max_s"] < 2.1e-4


def test_manifest_accumulates_across_imports(tmp_path, mapping):
    out = tmp_path / "d"
    import_logs([write_csv(tmp_path / "a.csv", synth_log())], mapping, out, "clean", "estimation")
    import_logs([write_mat(tmp_path / "b.mat", synth_log(seed=3))], mapping, out, "clean",
                "validation")
    man = dataset.read_manifest(out)
    assert man[["flight_id", "split"]].values.tolist() == [["a", "estimation"],
                                                           ["b", "validation"]]
    assert [f.flight_id for f in dataset.load_flights(out, "clean")] == ["a", "b"]


def test_bad_arguments(tmp_path, mapping):
    src = write_csv(tmp_path / "a.csv", synth_log())
    with pytest.raises(ConfigError, match="unknown regime 'cruise'"):
        import_logs([src], mapping, tmp_path / "d", "cruise", "estimation")
    with pytest.raises(ConfigError, match="unknown split 'train'"):
        import_logs([src], mapping, tmp_path / "d", "clean", "train")
    dup = write_mat(tmp_path / "a.mat", synth_log())
    with pytest.raises(DataError, match="flight id 'a' also comes from .*a.csv"):
        import_logs([src, dup], mapping, tmp_path / "d", "clean", "estimation")
    with pytest.raises(DataError, match="no such file"):
        import_logs([tmp_path / "absent.csv"], mapping, tmp_path / "d", "clean", "estimation")


def test_conversion_table_is_what_is_applied(tmp_path):
    """A mapping in other units of the same quantities gives the same flight."""
    log = synth_log()
    alt = dict(log, V=convert(log["V"], "m/s", "km/h"), AZ=log["AZ"] / 9.80665,
               H=convert(log["H"], "m", "ft"))
    m1 = write_mapping(tmp_path / "m1.toml")
    m2 = write_mapping(tmp_path / "m2.toml")
    m2.write_text(m2.read_text()
                  .replace('expr = "-AZ", unit = "m/s^2"', 'expr = "-AZ", unit = "g"')
                  .replace('"0.5 * RHO * V**2"', '"0.5 * RHO * (V/3.6)**2"')
                  .replace('channel = "V", unit = "m/s"', 'channel = "V", unit = "km/h"')
                  .replace('channel = "H", unit = "m"', 'channel = "H", unit = "ft"'))
    a = import_logs([write_csv(tmp_path / "a.csv", log)], m1, tmp_path / "d1", "clean",
                    "estimation")[0]
    b = import_logs([write_csv(tmp_path / "a2.csv", alt)], m2, tmp_path / "d2", "clean",
                    "estimation")[0]
    da, db = dataset.read_flight(a.path).data, dataset.read_flight(b.path).data
    np.testing.assert_allclose(da.to_numpy(), db.to_numpy(), rtol=1e-12)


def test_optional_columns_and_switching_off_cross_checks(tmp_path):
    mapping = write_mapping(tmp_path / "m.toml")
    text = mapping.read_text().replace(
        '[columns]', '[columns]\nq_dps = { channel = "Q", unit = "rad/s", optional = true }', 1)
    mapping.write_text(text)
    log = synth_log()
    log["THETA"] = np.radians(log["THETA"])  # pitch in rad, declared deg
    src = write_csv(tmp_path / "a.csv", log)
    with pytest.raises(DataError, match="an angle in rad declared as deg"):
        import_logs([src], mapping, tmp_path / "d", "clean", "estimation")
    mapping.write_text(text + "\n[checks]\nconsistency = false\n")
    (res,) = import_logs([src], mapping, tmp_path / "d", "clean", "estimation")
    f = dataset.read_flight(res.path)
    assert "q_dps" not in f.data.columns
    assert f.meta.extra["skipped_optional_columns"] == ["q_dps"]


def test_mat_with_several_arrays_needs_a_variable(tmp_path, mapping):
    import scipy.io

    from tests.ingest.synth import as_matrix

    log = synth_log()
    p = tmp_path / "two.mat"
    scipy.io.savemat(p, {"flight": as_matrix(log), "calib": np.eye(3)})
    with pytest.raises(DataError, match="several 2-D arrays .calib, flight.; name one"):
        import_logs([p], mapping, tmp_path / "d", "clean", "estimation")
    mapping.write_text(mapping.read_text() + '\n[[overrides]]\nmatch = "two.mat"\n'
                       'source.variable = "flight"\n')
    (res,) = import_logs([p], mapping, tmp_path / "d", "clean", "estimation")
    assert res.n_samples == 500


def test_lowpass_columns(tmp_path):
    mapping = write_mapping(tmp_path / "m.toml")
    mapping.write_text(mapping.read_text().replace(
        "[columns]", "[columns]\nelevator_lp_deg = { channel = \"DE\", unit = \"deg\", "
        "lowpass_hz = 2.0 }\nelevator_zp_deg = { channel = \"DE\", unit = \"deg\", "
        "lowpass_hz = 2.0, zero_phase = true }", 1))
    log = synth_log()
    slow = log["DE"].copy()
    log["DE"] = slow + 0.3 * np.sin(2 * np.pi * 8.0 * log["T"])  # 8 Hz vibration
    (res,) = import_logs([write_csv(tmp_path / "a.csv", log)], mapping, tmp_path / "d", "clean",
                         "estimation")
    f = dataset.read_flight(res.path)
    np.testing.assert_array_equal(f.data["elevator_deg"], log["DE"])  # unfiltered stays raw
    zp = f.data["elevator_zp_deg"].to_numpy()
    assert np.abs(zp - slow)[25:-25].max() < 0.01  # vibration gone, no delay
    lp = f.data["elevator_lp_deg"].to_numpy()
    assert np.abs(lp - slow)[25:].max() < 0.06  # causal: vibration gone, a little delay
    assert f.meta.extra["columns"]["elevator_lp_deg"]["lowpass"] == {
        "hz": 2.0, "order": 2, "zero_phase": False}
    mapping.write_text(mapping.read_text().replace("lowpass_hz = 2.0 }", "lowpass_hz = 20.0 }"))
    with pytest.raises(DataError, match="'elevator_lp_deg': lowpass_hz 20 must lie below the "
                                        "Nyquist frequency 12.5 Hz"):
        import_logs([tmp_path / "a.csv"], mapping, tmp_path / "e", "clean", "estimation")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda log: log["T"].__setitem__(300, log["T"][298]),
         r"b.asc: time is not increasing at sample 301 \(11.96 s then 11.92 s\)"),
        (lambda log: log.__setitem__("DE", np.full(500, -2.0)),
         r"b.asc: column 'elevator_deg' \(from DE in deg\) is constant at -2; a signal is "
         r"expected"),
        (lambda log: log.__setitem__("AZ", -log["AZ"]),
         r"b.asc: column 'az_g' \(from -AZ in m/s\^2\) has median -1.* flip the sign"),
    ],
)
def test_bad_ascii_logs_name_file_column_and_channel(tmp_path, mapping, edit, message):
    log = synth_log()
    edit(log)
    src = write_ascii(tmp_path / "b.asc", log)
    with pytest.raises(DataError, match=message):
        import_logs([src], mapping, tmp_path / "d", "clean", "estimation")
    assert flights_in(tmp_path / "d") == []


# -- channel folders, constants, selection --------------------------------------------------------

MASS = """
[constants]
mass_kg = "ramp mass, kg"

[[overrides]]
match = "heavy*"
constants.mass_kg = 8000.0
"""
WEIGHT = 'weight_lbs = { expr = "mass_kg * g0", unit = "N" }\n'


def folder_mapping(tmp_path, extra: str = "", columns: str = "") -> Path:
    text = FOLDER_MAPPING_TOML.replace("[columns]\n", "[columns]\n" + columns) + extra
    p = tmp_path / "folder.toml"
    p.write_text(text)
    return p


def test_channel_folder_without_time_file_takes_the_mapping_rate(tmp_path):
    log = synth_log()
    folder = write_channel_folder(tmp_path / "flight7", log, skip=("T",))
    (res,) = import_logs([folder], folder_mapping(tmp_path), tmp_path / "d", "clean",
                         "estimation")
    f = dataset.read_flight(res.path)
    assert res.flight_id == "flight7" and res.sample_rate_hz == 25.0 and len(f) == 500
    np.testing.assert_allclose(f.data["time_s"], np.arange(500) / 25.0, atol=1e-12)
    np.testing.assert_allclose(f.data["az_g"], -log["AZ"] / 9.80665, rtol=1e-12)
    assert "sample_rate_hz = 25 Hz" in f.meta.extra["time_from"]
    assert f.meta.extra["source_format"] == "channels" and f.meta.extra["source_file"] == "flight7"
    with_time = write_channel_folder(tmp_path / "flight8", log)
    (res,) = import_logs([with_time], folder_mapping(tmp_path), tmp_path / "d", "clean",
                         "estimation")
    assert "time_from" not in dataset.read_meta(res.path).extra
    slow = dict(log, T=log["T"] * 2)  # 12.5 Hz against the mapping's 25 Hz
    write_channel_folder(tmp_path / "flight9", slow)
    with pytest.raises(DataError, match="time channel steps 0.08 s, but the mapping's "
                                        "source.sample_rate_hz is 25 Hz"):
        import_logs([tmp_path / "flight9"], folder_mapping(tmp_path), tmp_path / "d", "clean",
                    "estimation")


def test_a_folder_needs_a_time_file_or_a_rate(tmp_path):
    folder = write_channel_folder(tmp_path / "f", synth_log(), skip=("T",))
    m = folder_mapping(tmp_path)
    m.write_text(m.read_text().replace("sample_rate_hz = 25.0", ""))
    with pytest.raises(DataError, match="no channel named 'T'.*needed for column 'time_s'; a log "
                                        "without a time channel needs source.sample_rate_hz"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation")


def test_constants_from_the_mapping_an_override_or_set(tmp_path):
    log = synth_log()
    light = write_channel_folder(tmp_path / "light7", log)
    heavy = write_channel_folder(tmp_path / "heavy7", log)
    m = folder_mapping(tmp_path, MASS, WEIGHT)
    with pytest.raises(DataError, match="light7: constant 'mass_kg' \\(ramp mass, kg\\) has no "
                                        "value for this log; give it with --set mass_kg=VALUE"):
        import_logs([heavy, light], m, tmp_path / "d", "clean", "estimation")
    assert not (tmp_path / "d").exists()  # nothing half-written
    res = import_logs([heavy, light], m, tmp_path / "d", "clean", "estimation",
                      constants={"mass_kg": 6700.0})  # --set wins over the mapping
    w = {r.flight_id: dataset.read_flight(r.path) for r in res}
    lbf = 6700.0 * 9.80665 / 4.4482216152605
    np.testing.assert_allclose(w["heavy7"].data["weight_lbs"], lbf, rtol=1e-12)
    np.testing.assert_allclose(w["light7"].data["weight_lbs"], lbf, rtol=1e-12)
    assert w["light7"].meta.extra["constants"] == {"mass_kg": {"value": 6700.0, "from": "--set"}}
    (res,) = import_logs([heavy], m, tmp_path / "e", "clean", "estimation")
    meta = dataset.read_meta(res.path)
    assert meta.extra["constants"] == {"mass_kg": {"value": 8000.0,
                                                   "from": "override 'heavy*'"}}
    np.testing.assert_allclose(dataset.read_flight(res.path).data["weight_lbs"],
                               8000.0 * 9.80665 / 4.4482216152605, rtol=1e-12)


def test_set_names_and_values_are_checked_before_any_work(tmp_path):
    folder = write_channel_folder(tmp_path / "f", synth_log())
    m = folder_mapping(tmp_path, MASS, WEIGHT)
    with pytest.raises(ConfigError, match="--set mas_kg: the mapping .* uses no constant "
                                          "'mas_kg' \\(its constants: mass_kg\\)"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation", constants={"mas_kg": 1})
    with pytest.raises(ConfigError, match="--set g0: 'g0' is a built-in constant"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation", constants={"g0": 9.8})
    with pytest.raises(ConfigError, match="--set mass_kg: value must be a finite number"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation",
                    constants={"mass_kg": float("nan")})


def test_an_undeclared_name_is_neither_channel_nor_constant(tmp_path):
    folder = write_channel_folder(tmp_path / "f", synth_log())
    m = folder_mapping(tmp_path, columns='weight_lbs = { expr = "mass * g0", unit = "N" }\n')
    with pytest.raises(DataError, match="no channel named 'mass' and no constant of that name "
                                        ".*needed for column 'weight_lbs'"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation")
    # a constant that is also a channel of the log is refused, not silently one of them
    m = folder_mapping(tmp_path, "[constants]\nV = 100.0\n",
                       'v2_kt = { expr = "V * 1", unit = "m/s" }\n')
    with pytest.raises(DataError, match="'V' is both a channel of the log and a constant"):
        import_logs([folder], m, tmp_path / "d", "clean", "estimation")


SELECT = """
[select]
where = "H > {h} and V > 90"
min_duration_s = {m}
"""


def test_selection_makes_a_flight_of_each_long_enough_part(tmp_path):
    log = synth_log(n=1000)  # 40 s at 25 Hz
    log["H"] = np.where((log["T"] >= 5) & (log["T"] < 15) | (log["T"] >= 20) & (log["T"] < 22)
                        | (log["T"] >= 30), 4000.0, 1000.0) + 0.01 * log["T"]
    folder = write_channel_folder(tmp_path / "run3", log)
    m = folder_mapping(tmp_path, SELECT.format(h=3000, m=5.0))
    res = import_logs([folder], m, tmp_path / "d", "clean", "estimation")
    assert [r.flight_id for r in res] == ["run3_part1", "run3_part2"]  # the 2-s part dropped
    f1, f2 = (dataset.read_flight(r.path) for r in res)
    assert f1.data["time_s"].iloc[0] == 5.0 and len(f1) == 250
    assert f2.data["time_s"].iloc[0] == 30.0 and len(f2) == 250
    assert f1.meta.extra["part"] == [1, 2]
    sel = res[0].selection
    assert sel == f2.meta.extra["selection"]
    assert sel == {"where": "H > 3000 and V > 90", "min_duration_s": 5.0,
                   "source_duration_s": 40.0, "selected_s": 22.0, "kept_s": 20.0,
                   "parts_kept": 2, "parts_dropped": 1, "dropped_s": 2.0}
    with pytest.raises(DataError, match="run3: select.where 'H > 3000 and V > 90' keeps no part "
                                        "of at least 30 s \\(selected 22 s of 40 s in 3 part"):
        import_logs([folder], folder_mapping(tmp_path, SELECT.format(h=3000, m=30)),
                    tmp_path / "e", "clean", "estimation")


def test_one_selected_part_keeps_the_flight_id_and_gaps_outside_it_do_not_matter(tmp_path):
    log = synth_log(n=1000)
    log["T"] = np.where(log["T"] < 30, log["T"], log["T"] + 5.0)  # a 5-s gap at 30 s
    log["H"] = np.where(log["T"] < 25, 4000.0, 1000.0)
    folder = write_channel_folder(tmp_path / "g", log)
    (res,) = import_logs([folder], folder_mapping(tmp_path, SELECT.format(h=3000, m=0)),
                         tmp_path / "d", "clean", "estimation")
    assert res.flight_id == "g" and res.n_samples == 625
    log["H"][:] = 4000.0  # now the gap lies inside the selection
    write_channel_folder(folder, log)
    with pytest.raises(DataError, match="g: time gap of 5.04 s after 29.96 s \\(1 gap"):
        import_logs([folder], folder_mapping(tmp_path, SELECT.format(h=3000, m=0)),
                    tmp_path / "e", "clean", "estimation")
    res = import_logs([folder], folder_mapping(tmp_path, SELECT.format(h=3000, m=0)),
                      tmp_path / "e", "clean", "estimation", split_at_gaps=True)
    assert [r.flight_id for r in res] == ["g_part1", "g_part2"]
