"""Campaigns with real JSBSim: determinism across jobs, resume, refusal, rejection."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pandas as pd
import pytest

from aoa_vs.dataset import (
    list_flight_files,
    read_flight,
    read_manifest,
    read_meta,
    write_flight,
    write_manifest,
)
from aoa_vs.errors import ConfigError, TrimError
from aoa_vs.flightgen import campaign as campaign_mod
from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.campaign import campaign_flown, manifest_rows, run_campaign
from aoa_vs.flightgen.scenario import load_scenario

from .scenarios import copy_rj90, write_scenario


def _bytes(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in list_flight_files(root)}


def test_same_bytes_with_one_or_two_jobs(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=2, duration=6.0))
    s1 = run_campaign([sc], tmp_path / "a", jobs=1)
    s2 = run_campaign([sc], tmp_path / "b", jobs=2)
    a, b = _bytes(tmp_path / "a"), _bytes(tmp_path / "b")
    assert len(a) == 3 and a == b
    assert s1.generated == s2.generated == 3 and s1.simulated_s > 3 * 6
    man = read_manifest(tmp_path / "a")
    ok = man[man.status == "ok"]
    assert sorted(ok.flight_id) == sorted(p.split("/")[-1][:-8] for p in a)
    assert {"gross_weight_lbs", "kcas_kt", "turbulence_seed", "reason", "path",
            "alpha_true_min_deg", "alpha_true_max_deg", "cas_true_max_kt"} <= set(man)
    first = read_flight(tmp_path / "a" / ok.path.iloc[0]).data
    assert ok.alpha_true_max_deg.iloc[0] == first.alpha_true_deg.max()
    pd.testing.assert_frame_equal(man, read_manifest(tmp_path / "b"))
    # Different seed: other conditions and turbulence.
    other = load_scenario(write_scenario(tmp_path, "tiny2", seed=99, structure=1,
                                         estimation=0, duration=6.0))
    run_campaign([other], tmp_path / "c", jobs=1)
    f_other = read_flight(list_flight_files(tmp_path / "c")[0]).data
    f_a = read_flight(tmp_path / "a" / next(k for k in a if "structure" in k)).data
    assert not f_other["turb_down_fps"].equals(f_a["turb_down_fps"])


def test_resume_regenerates_only_missing_or_invalid(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=2, duration=4.0))
    out = tmp_path / "out"
    run_campaign([sc], out, jobs=1)
    before = _bytes(out)
    files = list_flight_files(out)
    files[0].unlink()
    files[1].write_bytes(b"not parquet")
    (files[2].parent / ".junk.parquet.123.tmp").write_bytes(b"half")
    s = run_campaign([sc], out, jobs=1)
    assert (s.generated, s.skipped) == (2, 1)
    assert _bytes(out) == before
    assert not list(out.glob("**/.*.tmp"))


def test_resume_after_kill(tmp_path):
    scen = write_scenario(tmp_path, structure=0, estimation=8, duration=240.0)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "aoa_vs", "generate", str(scen), "--out", str(out),
           "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list_flight_files(out) if out.exists() else []) < 2:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list_flight_files(out))
    assert 2 <= done_before < 8, "the run finished before it could be killed"
    for p in list_flight_files(out):
        read_flight(p)  # every file under a real name is complete
    s = run_campaign([load_scenario(scen)], out, jobs=1)
    assert s.skipped == done_before and s.generated == 8 - done_before
    man = read_manifest(out)
    assert (man.status == "ok").sum() == 8


def test_refuses_output_of_another_scenario_unless_forced(tmp_path):
    a = load_scenario(write_scenario(tmp_path, "alpha", structure=1, estimation=0,
                                     duration=3.0))
    b = load_scenario(write_scenario(tmp_path, "beta", seed=5, structure=1, estimation=0,
                                     duration=3.0))
    out = tmp_path / "out"
    run_campaign([a], out, jobs=1)
    with pytest.raises(ConfigError, match="--force") as err:
        run_campaign([b], out, jobs=1)
    assert "alpha" in str(err.value)
    changed = load_scenario(write_scenario(tmp_path, "alpha", seed=6, structure=1,
                                           estimation=0, duration=3.0))
    with pytest.raises(ConfigError, match="flights of another version of scenario 'alpha'"):
        run_campaign([changed], out, jobs=1)
    run_campaign([b], out, jobs=1, force=True)
    names = [p.name for p in list_flight_files(out)]
    assert names == ["beta-structure-0000.parquet"]
    assert set(read_manifest(out).scenario) == {"beta"}


#: A limit of the take-off regime (rj90.toml), raised: another version of the aircraft.
TAKEOFF_BANK = ("max_kcas = 210.0, max_bank_deg = 40.0", "max_kcas = 210.0, max_bank_deg = 45.0")


def test_flights_of_another_version_of_the_aircraft_are_refused_unless_forced(tmp_path):
    desc = copy_rj90(tmp_path / "aircraft")
    dirs = [desc.parent]
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=0, duration=3.0))
    out = tmp_path / "out"
    run_campaign([sc], out, jobs=1, aircraft_dirs=dirs)
    (path,) = list_flight_files(out)
    before = path.read_bytes()
    assert read_meta(path).extra["aircraft_sha256"] == load_airframe(desc).sha256
    assert read_manifest(out).aircraft_sha256.tolist() == [load_airframe(desc).sha256]
    # the same description: kept, not flown again
    s = run_campaign([sc], out, jobs=1, aircraft_dirs=dirs)
    assert (s.generated, s.skipped) == (0, 1) and path.read_bytes() == before
    assert campaign_flown([sc], out, dirs)
    # an edited description: refused in one line naming the folder and the aircraft
    text = desc.read_text()
    assert TAKEOFF_BANK[0] in text
    desc.write_text(text.replace(*TAKEOFF_BANK))
    assert not campaign_flown([sc], out, dirs)
    with pytest.raises(ConfigError) as err:
        run_campaign([sc], out, jobs=1, aircraft_dirs=dirs)
    msg = str(err.value)
    assert "flights of another version of aircraft 'rj90'" in msg and str(out) in msg
    assert "--force" in msg and "\n" not in msg
    assert path.read_bytes() == before
    # --force: flown again with the new description
    s = run_campaign([sc], out, jobs=1, aircraft_dirs=dirs, force=True)
    assert (s.generated, s.skipped) == (1, 0)
    new = load_airframe(desc).sha256
    assert read_meta(path).extra["aircraft_sha256"] == new and campaign_flown([sc], out, dirs)
    # a flight written before flights recorded the hash counts as another version
    old = read_flight(path)
    extra = {k: v for k, v in old.meta.extra.items() if k != "aircraft_sha256"}
    write_flight(path, old.data, replace(old.meta, extra=extra))
    with pytest.raises(ConfigError, match="another version of aircraft 'rj90'"):
        run_campaign([sc], out, jobs=1, aircraft_dirs=dirs)
    s = run_campaign([sc], out, jobs=1, aircraft_dirs=dirs, force=True)
    assert s.generated == 1 and read_meta(path).extra["aircraft_sha256"] == new


def test_an_edited_jsbsim_model_is_another_version_of_the_aircraft(tmp_path):
    desc = copy_rj90(tmp_path / "aircraft")
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=0, duration=3.0))
    out = tmp_path / "out"
    run_campaign([sc], out, jobs=1, aircraft_dirs=[desc.parent])
    engine = desc.parent / "rj90" / "Engines" / "rj90_tf14k.xml"
    engine.write_text(engine.read_text() + "<!-- edited -->\n")
    with pytest.raises(ConfigError, match="another version of aircraft 'rj90'"):
        run_campaign([sc], out, jobs=1, aircraft_dirs=[desc.parent])


def test_flights_of_another_jsbsim_version_are_refused_unless_forced(tmp_path, monkeypatch):
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=0, duration=3.0))
    out = tmp_path / "out"
    run_campaign([sc], out, jobs=1)
    (path,) = list_flight_files(out)
    flown = read_meta(path).extra["jsbsim_version"]
    assert read_manifest(out).jsbsim_version.tolist() == [flown] and campaign_flown([sc], out)
    # an upgraded JSBSim (every aircraft changes with it): the kept flight is stale
    monkeypatch.setattr(campaign_mod.jsbsim, "__version__", "99.0.0")
    assert not campaign_flown([sc], out)
    with pytest.raises(ConfigError, match=rf"flights of JSBSim {flown} \(this is 99\.0\.0\)"):
        run_campaign([sc], out, jobs=1)
    s = run_campaign([sc], out, jobs=1, force=True)
    assert (s.generated, s.skipped) == (1, 0)


def test_a_campaign_is_flown_only_when_every_planned_flight_is_there(tmp_path):
    """A campaign stopped by a flight it could not fly keeps a manifest of the flights it
    did: not a campaign to keep as if complete."""
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=1, duration=3.0))
    root = tmp_path / "data"
    assert not campaign_flown([sc], root)
    run_campaign([sc], root, jobs=1)
    assert campaign_flown([sc], root)
    rows = read_manifest(root)
    write_manifest(root, rows[rows["flight_id"] != rows["flight_id"].iloc[-1]]
                   .to_dict("records"))
    assert not campaign_flown([sc], root)
    write_manifest(root, [])  # a campaign whose first flight failed
    assert not campaign_flown([sc], root)
    changed = load_scenario(write_scenario(tmp_path, seed=12, structure=1, estimation=1,
                                           duration=3.0))
    run_campaign([sc], root, jobs=1)
    assert campaign_flown([sc], root) and not campaign_flown([changed], root)


def test_rejected_draws_are_replaced_and_listed(tmp_path):
    # Far below the take-off speeds the aircraft cannot trim, or trims so near its AoA limit
    # that the manoeuvres pass it: those draws are rejected.
    sc = load_scenario(write_scenario(tmp_path, structure=0, estimation=4, duration=3.0,
                                      extra=""))
    sc_text = (tmp_path / "tiny.toml").read_text().replace("kcas = [160, 180]",
                                                            "kcas = [60, 180]")
    (tmp_path / "tiny.toml").write_text(sc_text)
    sc = load_scenario(tmp_path / "tiny.toml")
    s = run_campaign([sc], tmp_path / "out", jobs=1)
    man = read_manifest(tmp_path / "out")
    rej = man[man.status == "rejected"]
    assert s.rejected == len(rej) > 0 and (man.status == "ok").sum() == 4
    assert rej.reason.str.startswith(("trim: ", "stall: ")).all() and (rej.path == "").all()
    assert rej.reason.str.startswith("trim: ").any()
    for fid in rej.flight_id:
        ok = man[(man.flight_id == fid) & (man.status == "ok")]
        assert len(ok) == 1 and ok.attempt.iloc[0] > rej[rej.flight_id == fid].attempt.max()
    # The run's manifest takes the rows of the flights it wrote from their metadata: the
    # same bytes as a manifest read back from the files.
    again = write_manifest(tmp_path / "again", manifest_rows(tmp_path / "out"))
    assert again.read_bytes() == (tmp_path / "out" / "manifest.parquet").read_bytes()


def test_untrimmable_scenario_names_flight_conditions_and_reason(tmp_path):
    p = write_scenario(tmp_path, structure=1, estimation=0, duration=3.0)
    p.write_text(p.read_text().replace("kcas = [160, 180]", "kcas = [50, 60]")
                 .replace("settle_s = 2.0", "settle_s = 2.0\nmax_attempts = 2"))
    with pytest.raises(TrimError) as err:
        run_campaign([load_scenario(p)], tmp_path / "out", jobs=1)
    msg = str(err.value)
    assert "tiny-structure-0000" in msg and "KCAS" in msg and "lbs" in msg
    assert "all 2 attempts rejected" in msg and "\n" not in msg
    assert len(read_manifest(tmp_path / "out")) == 0  # written, and empty


def test_manifest_lists_unreadable_files(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=0, duration=3.0))
    out = tmp_path / "out"
    run_campaign([sc], out, jobs=1)
    stray = out / "regime=clean" / "split=validation" / "x.parquet"
    stray.parent.mkdir(parents=True)
    stray.write_bytes(b"junk")
    run_campaign([sc], out, jobs=1)
    man = read_manifest(out)
    bad = man[man.status == "invalid"]
    assert list(bad.flight_id) == ["x"] and "x.parquet" in bad.reason.iloc[0]
    assert (man.status == "ok").sum() == 1


def test_campaign_grows_by_resume_and_refuses_to_shrink(tmp_path):
    small = load_scenario(write_scenario(tmp_path, structure=1, estimation=1, duration=3.0))
    out = tmp_path / "out"
    run_campaign([small], out, jobs=1)
    before = _bytes(out)
    grown = load_scenario(write_scenario(tmp_path, structure=1, estimation=3, duration=3.0))
    assert grown.digest == small.digest  # flight counts do not change what flight k is
    s = run_campaign([grown], out, jobs=1)
    assert (s.skipped, s.generated) == (2, 2)
    after = _bytes(out)
    assert all(after[k] == v for k, v in before.items()) and len(after) == 4
    with pytest.raises(ConfigError, match="beyond the scenario's split sizes"):
        run_campaign([small], out, jobs=1)
    run_campaign([small], out, jobs=1, force=True)
    assert _bytes(out) == before
    longer = load_scenario(write_scenario(tmp_path, structure=1, estimation=1, duration=4.0))
    assert longer.digest != small.digest


def test_quiet_stdout_is_safe_across_threads(capfd):
    import threading

    from aoa_vs.flightgen.campaign import quiet_native_stdout

    barrier = threading.Barrier(4)

    def work():
        with quiet_native_stdout():
            barrier.wait()
            os.write(1, b"native chatter\n")
            print("python chatter")

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    os.write(1, b"after\n")
    print("still here")
    out = capfd.readouterr().out
    assert "chatter" not in out and "after" in out and "still here" in out


def test_infeasible_mass_names_the_flight(tmp_path):
    p = write_scenario(tmp_path, structure=1, estimation=0, duration=3.0)
    p.write_text(p.read_text().replace("gross_weight_lbs = [68000, 78000]",
                                       "gross_weight_lbs = [20000, 21000]"))
    with pytest.raises(ConfigError, match=r"tiny\.toml: flight tiny-structure-0000 .*empty"):
        run_campaign([load_scenario(p)], tmp_path / "out", jobs=1)


def test_faults_table_injects_and_keeps_the_fault_free_vane(tmp_path):
    extra = ('\n[faults]\nprobability = 1.0\nsplits = ["estimation"]\nonset_s = [1.0, 2.0]\n'
             '[faults.bias]\nsize_deg = [2.0, 3.0]\n')
    sc = load_scenario(write_scenario(tmp_path, structure=1, estimation=1, duration=4.0,
                                      extra=extra))
    run_campaign([sc], tmp_path / "out", jobs=1)
    man = read_manifest(tmp_path / "out").set_index("split")
    est = read_flight(tmp_path / "out" / man.loc["estimation", "path"])
    fault = est.meta.extra["faults"]
    d = est.data
    diff = d["alpha_vane_deg"] - d["alpha_vane_nofault_deg"]
    on = d["time_s"] >= fault["onset_s"]
    assert fault["kind"] == "bias" and 2.0 <= abs(fault["size"]) <= 3.0
    assert (diff[~on] == 0).all() and abs(diff[on] - fault["size"]).max() < 1e-9
    assert man.loc["estimation", "fault_kind"] == "bias"
    struct = read_flight(tmp_path / "out" / man.loc["structure", "path"])
    assert struct.meta.extra["faults"] is None and pd.isna(man.loc["structure", "fault_kind"])
    assert (struct.data["alpha_vane_deg"] == struct.data["alpha_vane_nofault_deg"]).all()


def test_two_scenarios_of_one_regime_cannot_share_an_output(tmp_path):
    a = load_scenario(write_scenario(tmp_path, "one", structure=1, estimation=0))
    b = load_scenario(write_scenario(tmp_path, "two", structure=1, estimation=0))
    with pytest.raises(ConfigError, match="two scenarios for regime 'takeoff'"):
        run_campaign([a, b], tmp_path / "out", jobs=1)
    assert not (tmp_path / "out").exists()


def test_envelope_failures_on_every_attempt_are_a_scenario_error(tmp_path):
    p = write_scenario(tmp_path, structure=1, estimation=0, duration=20.0,
                       extra="\n[pilot]\nstick_norm = [1.0, 1.0]\nmanoeuvres = ['doublet']\n"
                             "pulse_s = [3.0, 3.0]\ngap_s = [0.0, 0.0]\n")
    p.write_text(p.read_text().replace("settle_s = 2.0", "settle_s = 2.0\nmax_attempts = 2"))
    with pytest.raises(ConfigError, match="all 2 attempts rejected; last: (stall|AoA|bank|over"
                                          "speed|left regime)"):
        run_campaign([load_scenario(p)], tmp_path / "out", jobs=1)
