"""The design study behind ``scenarios/fit-paper.toml`` on the realistic chain (not a benchmark).

For every candidate fit configuration and every DEVELOPMENT seed (scenario seed + 1000 k), the
paper-size campaigns of ``scenarios/{landing,takeoff,clean}.toml`` (generated with
``aoa-vs generate`` into ``DATA/k<k>``) are scored by 3-fold cross-validation over the 30
estimation flights (flight i in fold i mod 3, the structure flights always in training): max
MSE and max PSE in deg against the true AoA over the held-out flights. The dev seeds'
validation flights are scored too (the team's seed rule allows looking at them); the REPORTED
seeds (+10000 k) are never touched (k = 10, 20, ... refused: :mod:`aoa_vs.assess.seeds`).
Writes ``bench/results/design-realistic.json`` (the candidates' table; the prose of
``design-realistic.md`` reads it).

Usage: ``python bench/design_realistic.py --data out/dev --seeds 1,2,3``
(generate first: scenario copies with ``seed`` moved by 1000 k, ``aoa-vs generate ... --out
out/dev/k<k>``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

# this tree's package (the shared venv's editable install may be another checkout)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aoa_vs.assess.seeds import DEVELOPMENT_STEP, development_ks  # noqa: E402
from aoa_vs.dataset import list_flight_files, read_flight  # noqa: E402
from aoa_vs.errors import ConfigError  # noqa: E402
from aoa_vs.ident import FitConfig  # noqa: E402
from aoa_vs.ident.model import FPNARX  # noqa: E402

REGIMES = ("landing", "takeoff", "clean")
METRICS = ("cv_mse", "cv_pse", "val_mse", "val_pse")
W = "gross_weight_fms_lbs"
CLS = f"{W} * az_g / qbar_psf / 1000"
#: The previous design (TAS pooling, no lever-arm or bend terms) and no calibration: the
#: study scores the uncalibrated sensor.
PREVIOUS = FitConfig(inputs=("cls_norm", "elevator_deg", "stabilizer_deg", "q_dps", "ax_g"),
                     nu={"cls_norm": 15, "ax_g": 5}, derived={"cls_norm": CLS},
                     scheduling={"tas_kt": 1}, calibration={})


def candidate(nwq: int = 5, ncls2: int | None = None, sched: dict | None = None) -> FitConfig:
    """The previous design + ``W q / qbar`` lags 0..nwq (+ ``(W nz/qbar)^2`` lags 0..ncls2)."""
    inputs = (*PREVIOUS.inputs, "wq_norm") + (("cls2_norm",) if ncls2 is not None else ())
    derived = {**PREVIOUS.derived, "wq_norm": f"{W} * q_dps / qbar_psf / 1000"}
    nu = {**PREVIOUS.nu, "wq_norm": nwq}
    if ncls2 is not None:
        derived["cls2_norm"] = f"({CLS}) ** 2"
        nu["cls2_norm"] = ncls2
    return PREVIOUS.replace(inputs=inputs, derived=derived, nu=nu,
                            scheduling=sched or PREVIOUS.scheduling)


CANDIDATES = {
    "C0 base (fit-paper)": PREVIOUS,
    "C1 +wq5": candidate(),
    "C2 +wq5 +cls2[0]": candidate(ncls2=0),
    "C3 +wq5 +cls2[0..2]": candidate(ncls2=2),
    "C4 +wq5 +cls2[0..10]": candidate(ncls2=10),
    "C5 C2 mach-pooled": candidate(ncls2=0, sched={"mach_mach": 1}),
    "C6 C2 tas+mach": candidate(ncls2=0, sched={"tas_kt": 1, "mach_mach": 1}),
    "C7 C2 tas order2": candidate(ncls2=0, sched={"tas_kt": 2}),
    "C8 C3 mach-pooled": candidate(ncls2=2, sched={"mach_mach": 1}),
    "C9 C4 mach-pooled": candidate(ncls2=10, sched={"mach_mach": 1}),
    "C10 C3 mach order2": candidate(ncls2=2, sched={"mach_mach": 2}),
}


def flight_errors(model: FPNARX, flights) -> np.ndarray:
    """(mean |e|, max |e|) per flight of the free-run simulation against the true AoA."""
    out = []
    for f, y in zip(flights, model.simulate_many(flights), strict=True):
        e = y - f.data["alpha_true_deg"].to_numpy()[model.max_lag_:]
        out.append((np.mean(np.abs(e)), np.max(np.abs(e))))
    return np.array(out)


def score(cfg: FitConfig, struct, est, val, folds: int = 3) -> dict[str, float]:
    """CV over the estimation flights, then the fit on all of them against ``val``."""
    held = []
    for k in range(folds):
        model = FPNARX(cfg).fit(struct, [f for i, f in enumerate(est) if i % folds != k])
        held.append(flight_errors(model, [f for i, f in enumerate(est) if i % folds == k]))
    cv = np.vstack(held)
    v = flight_errors(FPNARX(cfg).fit(struct, est), val)
    return {"cv_mse": float(cv[:, 0].max()), "cv_pse": float(cv[:, 1].max()),
            "val_mse": float(v[:, 0].max()), "val_pse": float(v[:, 1].max())}


@click.command()
@click.option("--data", type=click.Path(file_okay=False, path_type=Path), default="out/dev")
@click.option("--seeds", default="1,2,3",
              help="Development k's (DATA/k<k>; not a multiple of 10: those are REPORTED seeds).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default="bench/results/design-realistic-candidates.json")
def main(data: Path, seeds: str, out: Path) -> None:
    try:
        ks = development_ks(seeds, "--seeds")
    except ConfigError as exc:
        raise click.UsageError(str(exc)) from None
    per: dict[str, dict[str, dict[str, float]]] = {n: {} for n in CANDIDATES}
    for k in ks:
        for regime in REGIMES:
            root = data / f"k{k}"
            split = {s: [read_flight(p) for p in list_flight_files(root, regime, s)]
                     for s in ("structure", "estimation", "validation")}
            for name, cfg in CANDIDATES.items():
                per[name][f"k{k}:{regime}"] = row = score(cfg, *split.values())
                click.echo(f"{name:24s} k={k} {regime:8s} " +
                           " ".join(f"{m}={row[m]:.3f}" for m in METRICS), err=True)
    table = {name: {r: {m: {"median": float(np.median(v)), "worst": float(np.max(v)),
                            "seeds": v}
                        for m in METRICS
                        for v in [[rows[f"k{k}:{r}"][m] for k in ks]]}
                    for r in REGIMES}
             for name, rows in per.items()}
    out.write_text(json.dumps({"seeds_k": ks, "step": DEVELOPMENT_STEP, "candidates": table},
                              indent=1))


if __name__ == "__main__":  # pragma: no cover
    main()
