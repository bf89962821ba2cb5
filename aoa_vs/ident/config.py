"""Fit configuration: the settings of both FP-NARX phases as a frozen dataclass.

The defaults are the project's recommended design (``scenarios/fit-paper.toml``, the same
values; :data:`RECOMMENDED_FILE`): the lift-equation regressor ``W n_z / qbar`` with the FMS
gross weight (lags 0..15) and its square (lags 0..2), elevator, stabilizer, pitch rate,
``ax_g`` (lags 0..5) and ``W q / qbar`` (lags 0..5, the IMU lever arm), degree 1, every
candidate, parameters linear in Mach, the true AoA as target, with an in-flight calibration
design (``[calibration]``). The paper's own Table-1
configuration (the vane as target, the seven inputs u1..u7, degree 2, SDC with 22 terms,
parameters of ``ax_g`` order 1 and ``tas_kt`` orders 1-2) is :meth:`FitConfig.paper_table1`
and the shipped file ``scenarios/fit-paper-table1.toml``: without the gross weight it cannot
tell a heavy slow flight from a light fast one, and scores 4-5x worse on the rj90.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..dataset import PAPER_INPUTS, unit_of
from ..errors import ConfigError, DataError
from ..fields import FieldError, Fields, as_integer, as_string
from ..tomlfile import Table, read_toml

SELECTIONS = ("sdc", "err", "all", "fp-sdc", "fp-err")
STOPS = ("max_terms", "threshold", "aic", "bic")
ESTIMATORS = ("ols", "wls")
ORDER_CHOICES = ("fixed", "cv", "bic")
OFFSETS = ("shared", "median")


#: The shipped file whose values the defaults are (a test holds the two together).
RECOMMENDED_FILE = "fit-paper.toml"

#: The derived signals of the recommended design, with the FMS gross weight (the weight the
#: aircraft knows): the lift-equation regressor W n_z / qbar (klb/psf), its square (the bend of
#: the lift curve) and W q / qbar, whose lags 0..5 let the fit take the IMU lever-arm term
#: x q_dot / g out of n_z (scenarios/fit-paper.toml explains the choice).
_CLS = "gross_weight_fms_lbs * az_g / qbar_psf / 1000"
_DERIVED = {"cls_norm": _CLS, "cls2_norm": f"({_CLS}) ** 2",
            "wq_norm": "gross_weight_fms_lbs * q_dps / qbar_psf / 1000"}
#: Its in-flight calibration design (examples/calibration.toml, docs/calibration.md).
_CALIBRATION = {"window_s": 30.0, "min_window_s": 10.0, "entry_error_prior": 0.03,
                "flag_error": 0.03, "flag_z": 4.25, "airframe_offset_std_deg": 0.1,
                "airframe_slope_std": 0.005}

#: Paper Table 1 (landing regime): every field :meth:`FitConfig.paper_table1` sets.
PAPER_TABLE1: dict[str, Any] = {
    "target": "alpha_vane_deg", "inputs": PAPER_INPUTS, "ny": 0, "nu": 1, "delay": 0,
    "degree": 2, "constant": True, "selection": "sdc", "alpha": 0.2, "beta": 0.8,
    "max_terms": 22, "stop": "max_terms", "threshold": 0.0, "sdc_parameters": "flight",
    "scheduling": {"ax_g": 1, "tas_kt": 2}, "scheduling_orders": "fixed", "estimator": "ols",
    "flight_offsets": "shared", "rank_tol": 1e-9, "cv_folds": 5, "terms": (), "derived": {},
    "calibration": {},
}


@dataclass(frozen=True)
class FitConfig:
    """Settings of both phases of the FP-NARX identification.

    Parameters
    ----------
    target : column the virtual sensor reconstructs (the model output ``y``).
    inputs : virtual-sensor input columns ``u_i`` (any contract column with a unit suffix).
    ny : AR order, lags ``y[t-1] .. y[t-ny]`` of the model's own output (fed back in simulation).
    nu : X order, one int for every input or a mapping input -> order; input ``u_i`` enters
        with lags ``delay_i .. delay_i + nu_i``.
    delay : input delay ``d_i`` in samples, int or mapping.
    degree : polynomial degree ``l`` of the monomials (eq. 1).
    constant : include the constant regressor ``p_0 = 1`` (always selected first).
    selection : ``"sdc"`` (eq. 3), ``"err"`` (eq. 2 only), ``"all"`` (every candidate, no FROLS),
        or the FP-aware ``"fp-sdc"`` / ``"fp-err"``: each candidate scored with its pooled block
        ``p_i kron ell`` (eq. 8) over all structure flights (:mod:`aoa_vs.ident.grouped`; use
        ``stop = "bic"``; ``fp-sdc`` needs ``ny = 0``).
    alpha, beta : SDC weights (eq. 3).
    max_terms : most regressors kept, the constant included.
    stop : ``"max_terms"``; ``"threshold"`` (also stop when the best criterion, in %, falls below
        ``threshold``); ``"aic"`` / ``"bic"`` (stop when the information criterion of the
        flight-averaged simulation error stops falling).
    sdc_parameters : ``"flight"`` (each structure flight's own least-squares parameters behind the
        simulation error of SDC) or ``"pooled"`` (one parameter vector for all structure flights).
    scheduling : scheduling signal -> polynomial order ``r_s`` (eq. 7); ``{}`` gives a plain NARX.
    scheduling_orders : ``"fixed"`` uses ``scheduling`` as given; ``"cv"`` (leave-flights-out
        cross-validation) or ``"bic"`` choose each order in ``0..r_s`` from the data.
    estimator : ``"ols"`` (eq. 20) or ``"wls"`` (weighted by the per-flight variances, eq. 14).
    flight_offsets : ``"shared"`` (the paper: one constant serves every flight) or ``"median"``
        (multi-run estimation: each estimation flight gets its own offset, a nuisance parameter,
        so that a per-flight bias of unrecorded origin (mass, vane calibration) does not leak
        into the other parameters; the model's constant is the median of those offsets). Needs
        the constant regressor.
    rank_tol : relative singular-value tolerance below which pooled columns count as dependent.
    cv_folds : number of flight folds for ``scheduling_orders = "cv"``.
    derived : extra signals computed from data columns, name -> expression (the
        :mod:`aoa_vs.ingest.expr` language: ``+ - * / **``, ``sqrt``, ``atan2``, ...), e.g.
        ``{"cl_proxy_norm": "gross_weight_lbs * az_g / qbar_psf / 1000"}``; usable in ``inputs``
        and ``scheduling`` like any column (the lift-equation regressor W nz / qbar is not a
        polynomial of the paper's inputs).
    terms : a fixed structure, e.g. Table 1's 22 regressors as strings (``"az_g[t-1]"``,
        ``"u[t]*v[t-1]"``, ``"ax_g[t]^2"``, ``"1"``); when given, phase (a) is skipped.
    calibration : the ``[calibration]`` table: in-flight calibration design
        (:class:`aoa_vs.calibration.CalibrationDesign`); when given, the fit also
        learns the calibration's figures and the model file records them. ``{}``: none.
    """

    target: str = "alpha_true_deg"
    inputs: tuple[str, ...] = ("cls_norm", "elevator_deg", "stabilizer_deg", "q_dps", "ax_g",
                               "wq_norm", "cls2_norm")
    ny: int = 0
    nu: int | dict[str, int] = field(default_factory=lambda: {"cls_norm": 15, "ax_g": 5,
                                                              "wq_norm": 5, "cls2_norm": 2})
    delay: int | dict[str, int] = 0
    degree: int = 1
    constant: bool = True
    selection: str = "all"
    alpha: float = 0.2
    beta: float = 0.8
    max_terms: int = 22
    stop: str = "max_terms"
    threshold: float = 0.0
    sdc_parameters: str = "flight"
    scheduling: dict[str, int] = field(default_factory=lambda: {"mach_mach": 1})
    scheduling_orders: str = "fixed"
    estimator: str = "ols"
    flight_offsets: str = "shared"
    rank_tol: float = 1e-9
    cv_folds: int = 5
    terms: tuple[str, ...] = ()
    derived: dict[str, str] = field(default_factory=lambda: dict(_DERIVED))
    calibration: dict[str, Any] = field(default_factory=lambda: dict(_CALIBRATION))

    @classmethod
    def paper_table1(cls, **changes: Any) -> FitConfig:
        """The paper's Table-1 configuration (landing regime), with ``changes`` applied."""
        return cls(**{**PAPER_TABLE1, **changes})

    def __post_init__(self) -> None:
        _validate(self)  # also normalises: lists to tuples, mappings to dicts, ints to floats
        if self.calibration:
            from ..calibration import parse_design

            object.__setattr__(self, "calibration", parse_design(self.calibration))

    # -- derived quantities -------------------------------------------------------------
    def nu_of(self, name: str) -> int:
        """X order of input ``name``."""
        return self.nu if isinstance(self.nu, int) else int(self.nu.get(name, 1))

    def delay_of(self, name: str) -> int:
        """Delay ``d_i`` of input ``name`` in samples."""
        return self.delay if isinstance(self.delay, int) else int(self.delay.get(name, 0))

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Target, inputs and scheduling signals (derived signals by their names)."""
        out = [self.target, *self.inputs]
        out += [s for s in self.scheduling if s not in out]
        return tuple(out)

    @property
    def columns(self) -> tuple[str, ...]:
        """Every data column a fit reads (derived signals replaced by the columns they use)."""
        return expand_derived(self.signal_names, self.derived)

    def replace(self, **changes: Any) -> FitConfig:
        """A copy with some fields changed (validated like a new config)."""
        known = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(known))
        if unknown:
            raise ConfigError(f"FitConfig: unknown key '{unknown[0]}' (known: "
                              f"{', '.join(sorted(known))})")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON/TOML-ready dict of every field."""
        d = dataclasses.asdict(self)
        d["inputs"] = list(self.inputs)
        d["terms"] = list(self.terms)
        if not d["calibration"]:
            del d["calibration"]  # configurations without one keep their old form
        return d

    # -- loading --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "fit configuration") -> FitConfig:
        """Build from a mapping (a parsed TOML file, a model's JSON); errors name ``source``
        and the key."""
        return cls.from_table(Table(d, source))

    @classmethod
    def from_toml(cls, path: str | Path) -> FitConfig:
        """Read a fit configuration file (see ``aoa_vs/ident/default_fit.toml``)."""
        return cls.from_table(read_toml(path, "fit configuration file"))

    @classmethod
    def from_table(cls, t: Table) -> FitConfig:
        """The configuration of a TOML :class:`~aoa_vs.tomlfile.Table`: its keys, or those of
        its only table ``[fit]``. A file (or a model's ``config``) without a ``[calibration]``
        table has no calibration, whatever the default: a calibration is a design choice the
        file must state (and a model saved without one must load without one)."""
        if t.keys() == ["fit"] and isinstance(t.data["fit"], Mapping):
            t = t.table("fit")
        kw = {k: get(t, k) for k, get in _GETTERS.items() if t.has(k)}
        return t.make(cls, **{"calibration": {}, **kw})


def _calibration(t: Table, key: str) -> dict[str, Any]:
    from ..calibration import parse_design

    return parse_design(t.table(key).data, t.where(key))


def _strings(t: Table, key: str) -> tuple[str, ...]:
    return t.strings(key, unique=False)  # a repeat is the configuration's error (named there)


#: How each field is read from TOML (the values are checked by FitConfig itself).
_GETTERS: dict[str, Callable[[Table, str], Any]] = {
    **dict.fromkeys(("ny", "degree", "max_terms", "cv_folds"), Table.integer),
    **dict.fromkeys(("alpha", "beta", "threshold", "rank_tol"), Table.number),
    **dict.fromkeys(("target", "selection", "stop", "scheduling_orders", "estimator",
                     "sdc_parameters", "flight_offsets"), Table.string),
    "constant": Table.boolean, "inputs": _strings, "terms": _strings,
    "nu": Table.integer_or_table, "delay": Table.integer_or_table,
    "scheduling": Table.integer_table, "derived": Table.string_table,
    "calibration": _calibration,
}
assert set(_GETTERS) == {f.name for f in dataclasses.fields(FitConfig)}


def parsed_derived(derived: Mapping[str, str]) -> dict[str, Any]:
    """Parsed expressions of the derived signals (a :class:`~aoa_vs.fields.FieldError` naming
    ``derived.<name>``)."""
    if not derived:
        return {}
    return dict(_parsed(tuple(derived.items())))


@functools.lru_cache(maxsize=32)
def _parsed(items: tuple[tuple[str, str], ...]) -> tuple[tuple[str, Any], ...]:
    # every flight a model reads or simulates asks again: parse (and compile) once
    from ..ingest.expr import parse_expression

    derived = dict(items)
    out = {}
    for name, text in derived.items():
        key = f"derived.{name}"
        try:
            expr = parse_expression(text, key)
        except ConfigError as exc:
            raise FieldError(key, str(exc).removeprefix(f"{key}: "), "FitConfig") from None
        bad = [c for c in expr.channels if not isinstance(c, str) or c in derived]
        if bad:
            raise FieldError(key, f"refers to {bad[0]!r} (use data column names; derived "
                                  "signals cannot use each other)", "FitConfig")
        out[name] = expr
    return tuple(out.items())


def expand_derived(names: Sequence[str], derived: Mapping[str, str]) -> tuple[str, ...]:
    """``names`` with each derived signal replaced by the data columns its expression reads."""
    exprs = parsed_derived({n: derived[n] for n in names if n in derived})
    out: list[str] = []
    for n in names:
        for c in (exprs[n].channels if n in exprs else (n,)):
            if c not in out:
                out.append(c)
    return tuple(out)


def _validate(c: FitConfig) -> None:
    f = Fields(c)
    target = f.string("target")
    inputs = f.strings("inputs", nonempty=True)
    scheduling = f.mapping("scheduling")
    derived = f.mapping("derived")
    for key, names in (("target", [target]), ("inputs", inputs), ("scheduling", scheduling),
                       ("derived", derived)):
        for col in names:
            try:
                unit_of(col)
            except DataError:
                raise f.error(key, f"column {col!r} has no unit suffix (a column name ends in "
                                   "its unit, e.g. tas_kt)") from None
    f.that(target not in inputs, "inputs", f"must not contain the target {target!r}")
    for key in ("nu", "delay"):
        if isinstance(getattr(c, key), Mapping):
            for name in f.mapping(key):
                f.item(key, name, as_integer, 0, 50)
                f.that(name in inputs, f"{key}.{name}", f"{name!r} is not one of the inputs")
        else:
            f.integer(key, 0, 50)
    for name in scheduling:
        f.item("scheduling", name, as_integer, 0, 6)
    f.that(target not in scheduling, "scheduling", f"must not contain the target {target!r}")
    for name in derived:
        f.item("derived", name, as_string)
    f.that(target not in derived, "target", "must be a data column, not a derived signal")
    parsed_derived(derived)
    ny = f.integer("ny", 0, 10)
    f.integer("degree", 1, 4)
    f.boolean("constant")
    selection = f.string("selection", SELECTIONS)
    f.that(selection != "fp-sdc" or ny == 0, "selection",
           "'fp-sdc' needs ny = 0 (its simulation error is the one-step error; with output "
           "lags use 'fp-err')")
    f.string("stop", STOPS)
    f.string("sdc_parameters", ("flight", "pooled"))
    f.string("estimator", ESTIMATORS)
    offsets = f.string("flight_offsets", OFFSETS)
    f.that(offsets == "shared" or c.constant, "flight_offsets",
           "'median' needs the constant regressor (constant = true)")
    f.string("scheduling_orders", ORDER_CHOICES)
    alpha, beta = f.number("alpha", 0.0), f.number("beta", 0.0)
    f.that(alpha + beta > 0, "alpha", "and beta must not both be 0")
    f.integer("max_terms", 1)
    f.number("threshold", 0.0)
    rank_tol = f.number("rank_tol", 0.0, lo_open=True)
    f.that(rank_tol < 1, "rank_tol", f"{rank_tol:g} is out of range (must be < 1)")
    f.integer("cv_folds", 2)
    f.strings("terms")
