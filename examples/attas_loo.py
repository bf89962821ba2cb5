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
import scipy.signal

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs import dataset  # noqa: E402
from aoa_vs.assess.figures import error_vs, save_png, vs_performance  # noqa: E402
from aoa_vs.assess.loo import (  # noqa: E402
    finite_or_none,
    in_sample,
    leave_one_out,
    markdown_table,
    worst,
)
from aoa_vs.fileio import write_text_atomic  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig  # noqa: E402
from aoa_vs.ingest.importer import import_logs  # noqa: E402

MANOEUVRES = ("fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat", "fAttas_qst01.asc")
LIFT_INPUTS = ("cl_norm", "elevator_deg", "qhat_norm")
ONBOARD_INPUTS = ("cl_lp_norm", "elevator_lp_deg", "qhat_lp_norm", "adothat_lp_norm")
#: the same, with the kinematic AoA rate in deg/s (its coefficient is then a lead time)
ONBOARD_DIM_INPUTS = ("cl_lp_norm", "elevator_lp_deg", "qhat_lp_norm", "adot_lp_dps")
POSTFLIGHT_INPUTS = ("cl_zp_norm", "elevator_zp_deg", "qhat_zp_norm", "adothat_zp_norm")

#: label -> configuration. The first is the issue's reference; figures are drawn for CHOSEN.
CONFIGS: dict[str, FitConfig] = {
    "least squares, all 120 degree-2 candidates, paper inputs, lags 0..1":
        FitConfig.paper_table1(selection="all", scheduling={}),
    "paper Table 1: SDC 22 terms, FP on ax_g (1), tas_kt (1, 2)": FitConfig.paper_table1(),
    "SDC 22 terms, no pooling": FitConfig.paper_table1(scheduling={}),
    "paper inputs, degree 1, lags 0..1 (15 terms)": FitConfig.paper_table1(
        degree=1, selection="all", scheduling={}),
    "lift inputs + stabilizer, degree 1, lag 0": FitConfig.paper_table1(
        inputs=(*LIFT_INPUTS, "stabilizer_deg"), nu=0, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lag 0, FP on tas_kt (1, 2)": FitConfig.paper_table1(
        inputs=LIFT_INPUTS, nu=0, degree=1, selection="all", scheduling={"tas_kt": 2}),
    "lift inputs, degree 2, SDC 7 terms": FitConfig.paper_table1(
        inputs=LIFT_INPUTS, nu=0, degree=2, max_terms=7, scheduling={}),
    "lift inputs + kinematic AoA rate, degree 1, lag 0": FitConfig.paper_table1(
        inputs=(*LIFT_INPUTS, "adothat_norm"), nu=0, degree=1, selection="all", scheduling={}),
    "least squares, all 45 degree-2 candidates of the on-board inputs, lags 0..1":
        FitConfig.paper_table1(inputs=ONBOARD_INPUTS, selection="all", scheduling={}),
    "lift + kinematic rate, low-passed 2 Hz (causal, on-board)": FitConfig.paper_table1(
        inputs=ONBOARD_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
    "lift + kinematic rate in deg/s, low-passed 2 Hz (causal)": FitConfig.paper_table1(
        inputs=ONBOARD_DIM_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
    "the same, per-flight offsets (constant = their median)": FitConfig.paper_table1(
        inputs=ONBOARD_DIM_INPUTS, nu=0, degree=1, selection="all", scheduling={},
        flight_offsets="median"),
    "lift at mass 17,550 kg - fuel used + kinematic rate, 2 Hz (causal)": FitConfig.paper_table1(
        inputs=("cl_fuel_lp_norm", *ONBOARD_INPUTS[1:]), nu=0, degree=1, selection="all",
        scheduling={}),
    "lift + kinematic rate, low-passed 1.5 Hz zero-phase (post-flight)": FitConfig.paper_table1(
        inputs=POSTFLIGHT_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lags 0..1": FitConfig.paper_table1(
        inputs=LIFT_INPUTS, nu=1, degree=1, selection="all", scheduling={}),
    "lift inputs, degree 1, lag 0": FitConfig.paper_table1(
        inputs=LIFT_INPUTS, nu=0, degree=1, selection="all", scheduling={}),
}
#: FP-aware structure selection (aoa_vs/ident/grouped.py: each candidate scored with its pooled
#: block, BIC stop) against the paper's two-phase selection on the same candidates and
#: scheduling: the Table-1 set, and the on-board inputs' degree-2 set scheduled on TAS.
TWO_PHASE = "paper Table 1: SDC 22 terms, FP on ax_g (1), tas_kt (1, 2)"
ONBOARD_FP = {"inputs": ONBOARD_INPUTS, "scheduling": {"tas_kt": 2}}
SELECTION: dict[str, FitConfig] = {
    "paper Table 1 candidates, FP on ax_g, tas_kt: fp-sdc, BIC stop (<= 22 terms)":
        FitConfig.paper_table1(selection="fp-sdc", stop="bic"),
    "paper Table 1 candidates, FP on ax_g, tas_kt: fp-err, BIC stop (<= 22 terms)":
        FitConfig.paper_table1(selection="fp-err", stop="bic"),
    "on-board inputs, degree 2, FP on tas_kt (1, 2): two-phase SDC 22 terms":
        FitConfig.paper_table1(**ONBOARD_FP),
    "on-board inputs, degree 2, FP on tas_kt (1, 2): fp-sdc, BIC stop (<= 22 terms)":
        FitConfig.paper_table1(**ONBOARD_FP, selection="fp-sdc", stop="bic"),
    "on-board inputs, degree 2, FP on tas_kt (1, 2): fp-err, BIC stop (<= 22 terms)":
        FitConfig.paper_table1(**ONBOARD_FP, selection="fp-err", stop="bic"),
}
CONFIGS.update(SELECTION)
CHOSEN = "lift + kinematic rate, low-passed 2 Hz (causal, on-board)"
IN_SAMPLE = "the chosen sensor fitted on all four (in-sample, not held out)"


def load_manoeuvres(attas: Path, work: Path) -> list[dataset.Flight]:
    """Import the four manoeuvres (the importer's checks included) and read them back."""
    res = import_logs([attas / m for m in MANOEUVRES], REPO / "mappings" / "attas.toml", work,
                      "clean", "estimation")
    return [dataset.read_flight(r.path) for r in res]


OFFSETS = "the same, per-flight offsets (constant = their median)"
AOA_BINS_DEG = (4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0)


def flight_path_aoa_deg(d, cutoff_hz: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """AoA from the flight path, ``sin(gamma) = sin(theta)cos(alpha) - cos(phi)cos(theta)
    sin(alpha)`` (no sideslip, no vertical wind), gamma from the pressure-altitude rate, and the
    measured AoA; every signal low-passed with zero phase (post-flight) at ``cutoff_hz``."""
    fs = 1.0 / float(np.median(np.diff(d["time_s"])))
    b, a = scipy.signal.butter(2, cutoff_hz / (fs / 2))

    def lp(x):
        return scipy.signal.filtfilt(b, a, np.asarray(x, dtype=float))

    hdot = lp(np.gradient(d["altitude_ft"].to_numpy() * 0.3048, d["time_s"].to_numpy()))
    sin_gamma = np.clip(hdot / lp(d["tas_kt"] * 0.514444), -1, 1)
    th, ph = np.radians(lp(d["theta_deg"])), np.radians(lp(d["phi_deg"]))
    amp, phase = np.hypot(np.sin(th), np.cos(ph) * np.cos(th)), np.arctan2(
        np.cos(ph) * np.cos(th), np.sin(th))
    return (np.degrees(np.arccos(np.clip(sin_gamma / amp, -1, 1)) - phase),
            lp(d["alpha_vane_deg"]))


def kinematic_aoa_rate_dps(d) -> np.ndarray:
    """AoA rate from the rates, specific forces and attitude (no sideslip; the measured AoA in
    the trigonometric terms), deg/s."""
    g0 = 9.80665
    alpha, th, ph = (np.radians(d[c].to_numpy()) for c in ("alpha_vane_deg", "theta_deg",
                                                              "phi_deg"))
    fz, fx = -d["az_g"].to_numpy() * g0, d["ax_g"].to_numpy() * g0  # body-axis specific forces
    v = d["tas_kt"].to_numpy() * 0.514444
    rate = ((fz + g0 * np.cos(th) * np.cos(ph)) * np.cos(alpha)
            + (g0 * np.sin(th) - fx) * np.sin(alpha)) / v
    return d["q_dps"].to_numpy() + np.degrees(rate)


def folds(flights: list[dataset.Flight]) -> list[list[dataset.Flight]]:
    """The training manoeuvres of each fold (all but the held-out one)."""
    return [[f for j, f in enumerate(flights) if j != i] for i in range(len(flights))]


def what_limits(flights: list[dataset.Flight], chosen_rows: list, stall_model: FPNARX) -> str:
    """Markdown: the measurements behind the held-out errors (README, "Flight-test data")."""
    lines = ["", "## What limits the held-out error", ""]
    model = FPNARX(CONFIGS[OFFSETS]).fit(flights, flights)
    lines += ["Each manoeuvre's own offset (all four fitted together, per-flight offsets; "
              "deg, minus their median):", "",
              "| " + " | ".join(f.flight_id for f in flights) + " |",
              "|" + "---|" * len(flights),
              "| " + " | ".join(f"{model.flight_offsets_[f.flight_id]:+.3f}" for f in flights)
              + " |", ""]
    lines += ["Training envelope of each fold (the three other manoeuvres) against the held-out "
              "one; the last column is the share of the held-out samples outside the envelope "
              "of the chosen sensor's inputs (`aoa_vs.assess.envelope`):", "",
              "| held out | its AoA, deg | its TAS, kt | training AoA, deg | training TAS, kt | "
              "outside |", "|---|---|---|---|---|---|"]
    for i, (held, res) in enumerate(zip(flights, chosen_rows, strict=True)):
        train = [f for j, f in enumerate(flights) if j != i]

        def rng(fs, col):
            x = np.concatenate([f.data[col].to_numpy() for f in fs])
            return f"{x.min():.1f} .. {x.max():.1f}"
        lines.append(f"| {held.flight_id} | {rng([held], 'alpha_vane_deg')} | "
                     f"{rng([held], 'tas_kt')} | {rng(train, 'alpha_vane_deg')} | "
                     f"{rng(train, 'tas_kt')} | {res.outside_envelope_frac:.0%} |")
    stall = flights[-1]
    chosen = stall_model  # the chosen sensor fitted without the stall approach
    y = stall.data["alpha_vane_deg"].to_numpy()[chosen.max_lag_:]
    e = chosen.simulate(stall) - y
    lines += ["", f"Error of the chosen sensor on {stall.flight_id} held out (virtual sensor - "
              "measured), by measured AoA:", "", "| AoA, deg | samples | mean error, deg | "
              "max abs error, deg |", "|---|---|---|---|"]
    for lo, hi in zip(AOA_BINS_DEG[:-1], AOA_BINS_DEG[1:], strict=True):
        m = (y >= lo) & (y < hi)
        if m.any():
            lines.append(f"| {lo:.0f} .. {hi:.0f} | {int(m.sum())} | {e[m].mean():+.2f} | "
                         f"{np.abs(e[m]).max():.2f} |")
    t = stall.data["time_s"].to_numpy()[chosen.max_lag_:]
    k = int(np.argmax(np.abs(e)))
    k_max = int(np.argmax(y))
    lines += ["", f"Its peak error ({e[k]:+.2f} deg) is at t = {t[k] - t[0]:.1f} s of "
              f"{t[-1] - t[0]:.0f} s, measured AoA {y[k]:.1f} deg; the AoA peaks ({y[k_max]:.1f} "
              f"deg) at t = {t[k_max] - t[0]:.1f} s."]
    lines += ["", "Kinematic AoA rate q + ((n_z-force + g cos(theta) cos(phi)) cos(alpha) + "
              "(g sin(theta) - x-force) sin(alpha)) / V (no sideslip, measured AoA) against "
              "the measured AoA's rate, mean over each manoeuvre:", "",
              "| manoeuvre | kinematic, deg/s | measured, deg/s | mean pitch rate, deg/s | "
              "pitch attitude start -> end, deg |", "|---|---|---|---|---|"]
    for f in flights:
        d = f.data
        lines.append(f"| {f.flight_id} | {kinematic_aoa_rate_dps(d).mean():+.3f} | "
                     f"{np.gradient(d['alpha_vane_deg'], d['time_s']).mean():+.3f} | "
                     f"{d['q_dps'].mean():+.3f} | {d['theta_deg'].iloc[0]:.1f} -> "
                     f"{d['theta_deg'].iloc[-1]:.1f} |")
    lines += ["", "Flight-path AoA theta - gamma (gamma from the pressure-altitude rate) against "
              "the measured AoA, both low-passed 0.2 Hz zero-phase:", "",
              "| manoeuvre | mean difference, deg | max abs difference, deg |", "|---|---|---|"]
    for f in flights:
        fp, measured = flight_path_aoa_deg(f.data)
        diff = fp - measured
        lines.append(f"| {f.flight_id} | {diff.mean():+.2f} | {np.abs(diff).max():.2f} |")
    return "\n".join(lines)


def selection_lines(rows: dict) -> str:
    """Markdown: FP-aware selection against the two-phase one on the same candidates."""
    lines = ["", "## FP-aware selection against the paper's two-phase selection", "",
             "Same candidates and scheduling, leave one manoeuvre out; max over the held-out "
             "manoeuvres that did not diverge of mean |e| / peak |e| (deg), and how many "
             "diverged (the stall approach qst01 lies outside the cruise manoeuvres' envelope):",
             "", "| candidates | selection | terms | max MSE / PSE | diverged |",
             "|---|---|---|---|---|"]
    families = {"paper Table 1 candidates, FP on ax_g (1), tas_kt (1, 2)":
                [TWO_PHASE, *[k for k in SELECTION if k.startswith("paper Table 1")]],
                "on-board inputs, degree 2, FP on tas_kt (1, 2)":
                [k for k in SELECTION if k.startswith("on-board")]}
    for family, labels in families.items():
        for label in labels:
            res = rows[label]
            ok = [r for r in res if not r.diverged]
            terms = "/".join(map(str, sorted({r.n_terms for r in res})))
            sel = label.split(": ")[-1] if ": " in label and label != TWO_PHASE else \
                "two-phase SDC 22 terms (paper)"
            cell = (f"{max(r.mean_abs_error_deg for r in ok):.3f} / "
                    f"{max(r.peak_abs_error_deg for r in ok):.2f}") if ok else "-"
            lines.append(f"| {family} | {sel} | {terms} | {cell} | "
                         f"{len(res) - len(ok)} of {len(res)} |")
    return "\n".join(lines)


@click.command()
@click.argument("attas", type=click.Path(path_type=Path),
                default=REPO.parent / "shared" / "flight-test" / "attas")
@click.option("--out", type=click.Path(path_type=Path), default=REPO / "examples" / "results")
def main(attas: Path, out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        flights = load_manoeuvres(attas, Path(tmp))
    rows = {label: leave_one_out(flights, cfg) for label, cfg in CONFIGS.items()}
    rows[IN_SAMPLE] = in_sample(flights, CONFIGS[CHOSEN])
    cfg = CONFIGS[CHOSEN]
    models = [FPNARX(cfg).fit(train, train) for train in folds(flights)]
    table = (markdown_table(rows) + "\n" + selection_lines(rows) + "\n"
             + what_limits(flights, rows[CHOSEN], models[-1]))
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
                                  "terms": r.n_terms, "diverged": r.diverged,
                                  "outside_envelope_frac": finite_or_none(
                                      r.outside_envelope_frac)} for r in res]}
            for label, res in rows.items()},
    }
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "attas_loo.md", table + "\n")
    write_text_atomic(out / "attas_loo.json", json.dumps(report, indent=1) + "\n")
    for held, train, model in zip(flights, folds(flights), models, strict=True):
        y_vs = model.simulate(held)
        d = held.data.iloc[model.max_lag_:]
        fig = vs_performance(d["time_s"].to_numpy(), d[cfg.target].to_numpy(), np.asarray(y_vs),
                             title=f"ATTAS {held.flight_id} held out, virtual sensor fitted on "
                                   "the other manoeuvres", target_column=cfg.target)
        save_png(fig, out / f"attas_loo_{held.flight_id}.png")
        if held is flights[-1]:  # the stall approach: where its error lies against the AoA
            train_aoa = np.concatenate([f.data[cfg.target].to_numpy() for f in train])
            label = f"{held.flight_id} held out"
            fig = error_vs({label: (d[cfg.target].to_numpy(), np.asarray(y_vs)
                                    - d[cfg.target].to_numpy())},
                           xlabel="measured AoA [deg]", n_bins=12,
                           title="ATTAS, sensor fitted on the cruise manoeuvres",
                           training_range={label: (float(train_aoa.min()),
                                                   float(train_aoa.max()))})
            save_png(fig, out / f"attas_loo_{held.flight_id}_error_vs_aoa.png")
    print(f"wrote {out}/attas_loo.md, attas_loo.json and attas_loo_*.png")


if __name__ == "__main__":
    main()
