"""Real JSBSim campaigns and models shared by the runtime, export and stream tests.

Each is a session fixture, built once (cached here: the ``conftest.py`` of tests/runtime,
tests/export and tests/cli import the fixtures, and all get the same directories):

* ``demo``: ``scenarios/demo.toml`` (3 structure, 6 estimation, 4 validation flights of 60 s)
  and three models fitted on it: ``scenarios/fit-paper.toml`` without calibration (the
  recommended sensor: derived
  lift regressor with the FMS weight, 15 lags, pooled on TAS), an output-feedback model
  (n_y = 2, degree 2, ERR selection, pooled on TAS, a weight-derived input) and a Table-1-style
  pooled degree-2 model (the paper's seven inputs, SDC, scheduling ax_g 1 / tas_kt 2);
* ``faults``: the small vane-fault campaign of tests/cli/test_monitor.py (8 fault-free
  estimation flights of 40 s, 6 validation flights of 30 s with a stuck, bias or drift
  fault), the fit-paper sensor fitted on it and a monitor calibrated by ``aoa-vs monitor``
  (in-sample residuals, fixed inflation 1.5, no figures: seconds instead of a minute).

Both also have ``models["calibrated"]``: the fit-paper sensor with the in-flight calibration
design of ``examples/calibration.toml`` (the same FP-NARX coefficients, plus the model file's
``calibration`` entry learned on the training flights).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import PAPER_INPUTS, list_flight_files, read_flight
from aoa_vs.ident import FitConfig, fit_dataset
from aoa_vs.runtime.calibration import read_design
from tests.cli.test_monitor import SCENARIO as FAULTS

ROOT = Path(__file__).parents[2]
FIT_PAPER = ROOT / "scenarios" / "fit-paper.toml"

FEEDBACK = FitConfig.paper_table1(
    target="alpha_vane_deg", inputs=("az_g", "ax_g", "qbar_psf", "tas_kt", "q_dps", "cl_norm"),
    ny=2, nu=1, degree=2, selection="err", max_terms=12, scheduling={"tas_kt": 1},
    derived={"cl_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"})
TABLE1 = FitConfig.paper_table1(
    target="alpha_true_deg", inputs=PAPER_INPUTS, ny=0, nu=1, degree=2, selection="sdc",
    max_terms=22, scheduling={"ax_g": 1, "tas_kt": 2})


def uncalibrated_config() -> FitConfig:
    """fit-paper.toml without in-flight calibration (whether or not the file has one)."""
    return FitConfig.from_toml(FIT_PAPER).replace(calibration={})


def calibrated_config() -> FitConfig:
    """fit-paper.toml with the calibration design of examples/calibration.toml."""
    return FitConfig.from_toml(FIT_PAPER).replace(
        calibration=read_design(ROOT / "examples" / "calibration.toml"))



@dataclass(frozen=True)
class Campaign:
    data: Path
    models: dict[str, Path]
    monitor: Path | None = None
    scenario: Path | None = None

    def files(self, *splits: str) -> list[Path]:
        return [p for s in splits for p in list_flight_files(self.data, "landing", s)]

    def flights(self, *splits: str):
        return [read_flight(p) for p in self.files(*splits)]


_CACHE: dict[str, Campaign] = {}


@pytest.fixture(scope="session")
def demo(tmp_path_factory) -> Campaign:
    if "demo" not in _CACHE:
        root = tmp_path_factory.mktemp("onboard-demo")
        data = root / "data"
        main(["generate", str(ROOT / "scenarios" / "demo.toml"), "--out", str(data),
              "--jobs", "2"])
        models = {"paper": fit_dataset(data, "landing", uncalibrated_config()).save(
            root / "paper.json")}
        for name, cfg in (("feedback", FEEDBACK), ("table1", TABLE1)):
            with warnings.catch_warnings():  # Table 1: tas_kt[t] x 1 = 1 x tas_kt (dependent)
                warnings.simplefilter("ignore", UserWarning)
                models[name] = fit_dataset(data, "landing", cfg).save(root / f"{name}.json")
        models["calibrated"] = fit_dataset(data, "landing", calibrated_config()).save(
            root / "calibrated.json")
        _CACHE["demo"] = Campaign(data, models)
    return _CACHE["demo"]


@pytest.fixture(scope="session")
def faults(tmp_path_factory) -> Campaign:
    if "faults" not in _CACHE:
        root = tmp_path_factory.mktemp("onboard-faults")
        scen, data, model = root / "faults.toml", root / "data", root / "paper.json"
        scen.write_text(FAULTS)
        main(["generate", str(scen), "--out", str(data), "--jobs", "2"])
        fit_dataset(data, "landing", uncalibrated_config()).save(model)
        main(["monitor", str(model), str(data), "--out", str(root / "monitor"),
              "--calibration-split", "estimation", "--calibration-residuals", "in-sample",
              "--inflation", "1.5", "--no-figures"])
        calibrated = fit_dataset(data, "landing", calibrated_config()).save(
            root / "calibrated.json")
        _CACHE["faults"] = Campaign(data, {"paper": model, "calibrated": calibrated},
                                    root / "monitor" / "monitor.json", scen)
    return _CACHE["faults"]
