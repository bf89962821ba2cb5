"""Leave-one-manoeuvre-out AoA virtual sensors on the DLR ATTAS flight-test records.

    .venv/bin/python examples/attas_loo.py [ATTAS_DIR] [--out examples/results]

Imports the four distinct manoeuvres (elevator, aileron, rudder, quasi-steady stall approach;
fAttasAilRud1.mat repeats Ail1 + Rud1 and the header file repeats qst01, so they are left out)
with ``mappings/attas.toml``, then for each configuration below fits on three manoeuvres and
simulates the fourth. Writes ``attas_loo.md``, ``attas_loo.json`` and one figure per held-out
manoeuvre for the chosen virtual sensor into ``--out``. See README, "Flight-test data".
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import click
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs import dataset  # noqa: E402
from aoa_vs.assess.figures import save_png, vs_performance  # noqa: E402
from aoa_vs.fileio import write_text_atomic  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig  # noqa: E402
from aoa_vs.ingest.importer import import_logs  # noqa: E402
from aoa_vs.ingest.loo import (  # noqa: E402
    finite_or_none,
    in_sample,
    leave_one_out,
    markdown_table,
    worst,
)

MANOEUVRES = ("fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat", "fAttas_qst01.asc")
LIFT_INPUTS = ("cl_norm", "elevator_deg", "qhat_norm")
ONBOARD_INPUTS = ("cl_lp_norm", "elevator_lp_deg", "qhat_lp_norm", "adothat_lp_norm")
POSTFLIGHT_INPUTS = ("cl_zp_norm", "elevator_zp_deg", "qhat_zp_norm", "adothat_zp_norm")

#: label -> configuration. The first is the issue's reference; figures are drawn for CHOSEN.
CONFIGS: dict[str, FitConfig] = {
    "least squares, all 120 degree-2 candidates, paper inputs, lags 0..1":
        FitConfig(selection="all", scheduling={}),
    "paper Table 1: SDC 22 terms, FP on ax_g (1), tas_kt (1, 2)": FitConfig(),
    "SDC 22 terms, no pooling": FitConfig(scheduling={}),
    "paper inputs, degree 1, lags 0..1 (15 terms)": FitConfig(degree=1, selection="all",
                                                               scheduling={}),
    "lift inputs + stabilizer, degree 1, lag 0": FitConfig(
        inputs=(*LIFT_INPUTS, "stabilizer_deg"), nu=0, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lag 0, FP on tas_kt (1, 2)": FitConfig(
        inputs=LIFT_INPUTS, nu=0, degree=1, selection="all", scheduling={"tas_kt": 2}),
    "lift inputs, degree 2, SDC 7 terms": FitConfig(
        inputs=LIFT_INPUTS, nu=0, degree=2, max_terms=7, scheduling={}),
    "lift inputs + kinematic AoA rate, degree 1, lag 0": FitConfig(
        inputs=(*LIFT_INPUTS, "adothat_norm"), nu=0, degree=1, selection="all", scheduling={}),
    "least squares, all 45 degree-2 candidates of the on-board inputs, lags 0..1": FitConfig(
        inputs=ONBOARD_INPUTS, selection="all", scheduling={}),
    "lift + kinematic rate, low-passed 2 Hz (causal, on-board)": FitConfig(
        inputs=ONBOARD_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
    "lift + kinematic rate, low-passed 1.5 Hz zero-phase (post-flight)": FitConfig(
        inputs=POSTFLIGHT_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lags 0..1": FitConfig(
        inputs=LIFT_INPUTS, nu=1, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lag 0": FitConfig(
        inputs=LIFT_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
}
CHOSEN = "lift + kinematic rate, low-passed 2 Hz (causal, on-board)"
IN_SAMPLE = "the chosen sensor fitted on all four (in-sample, not held out)"


def load_manoeuvres(attas: Path, work: Path) -> list[dataset.Flight]:
    """Import the four manoeuvres (the importer's checks included) and read them back."""
    res = import_logs([attas / m for m in MANOEUVRES], REPO / "mappings" / "attas.toml", work,
                      "clean", "estimation")
    return [dataset.read_flight(r.path) for r in res]


@click.command()
@click.argument("attas", type=click.Path(path_type=Path),
                default=REPO.parent / "shared" / "flight-test" / "attas")
@click.option("--out", type=click.Path(path_type=Path), default=REPO / "examples" / "results")
def main(attas: Path, out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        flights = load_manoeuvres(attas, Path(tmp))
    rows = {label: leave_one_out(flights, cfg) for label, cfg in CONFIGS.items()}
    rows[IN_SAMPLE] = in_sample(flights, CONFIGS[CHOSEN])
    table = markdown_table(rows)
    print(table)
    report = {
        "manoeuvres": [f.flight_id for f in flights],
        "target": "alpha_vane_deg (measured ALCG)",
        "metric": "per held-out flight: mean |e| (eq. 21) and max |e| (eq. 22), deg",
        "configurations": {
            label: {"config": CONFIGS[CHOSEN if label == IN_SAMPLE else label].to_dict(),
                    "max_mse_deg": finite_or_none(worst(res)[0]),
                    "max_pse_deg": finite_or_none(worst(res)[1]),
                    "held_out": [{"flight_id": r.flight_id,
                                  "mse_deg": finite_or_none(r.mean_abs_error_deg),
                                  "pse_deg": finite_or_none(r.peak_abs_error_deg),
                                  "bias_deg": finite_or_none(r.bias_deg),
                                  "terms": r.n_terms, "diverged": r.diverged} for r in res]}
            for label, res in rows.items()},
    }
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "attas_loo.md", table + "\n")
    write_text_atomic(out / "attas_loo.json", json.dumps(report, indent=1) + "\n")
    cfg = CONFIGS[CHOSEN]
    for i, held in enumerate(flights):
        train = [f for j, f in enumerate(flights) if j != i]
        model = FPNARX(cfg).fit(train, train)
        y_vs = model.simulate(held)
        d = held.data.iloc[model.max_lag_:]
        fig = vs_performance(d["time_s"].to_numpy(), d[cfg.target].to_numpy(), np.asarray(y_vs),
                             title=f"ATTAS {held.flight_id} held out, virtual sensor fitted on "
                                   "the other manoeuvres", target_column=cfg.target)
        save_png(fig, out / f"attas_loo_{held.flight_id}.png")
    print(f"wrote {out}/attas_loo.md, attas_loo.json and attas_loo_*.png")


if __name__ == "__main__":
    main()
