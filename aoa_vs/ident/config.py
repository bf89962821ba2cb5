"""Fit configuration: the settings of both FP-NARX phases as a frozen dataclass.

The defaults are the project's recommended design (``scenarios/fit-paper.toml``, the same
values; :data:`RECOMMENDED_FILE`): the lift-equation regressor ``W n_z / qbar`` with the FMS
gross weight (lags 0..15), elevator, stabilizer, pitch rate and ``ax_g`` (lags 0..5), degree
1, every candidate, parameters linear in TAS, the true AoA as target. The paper's own Table-1
configuration (the vane as target, the seven inputs u1..u7, degree 2, SDC with 22 terms,
parameters of ``ax_g`` order 1 and ``tas_kt`` orders 1-2) is :meth:`FitConfig.paper_table1`
and the shipped file ``scenarios/fit-paper-table1.toml``: without the gross weight it cannot
tell a heavy slow flight from a light fast one, and scores 4-5x worse on the rj90.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..dataset import PAPER_INPUTS, unit_of
from ..errors import ConfigError, DataError

SELECTIONS = ("sdc", "err", "all", "fp-sdc", "fp-err")
STOPS = ("max_terms", "threshold", "aic", "bic")
ESTIMATORS = ("ols", "wls")
ORDER_CHOICES = ("fixed", "cv", "bic")
OFFSETS = ("shared", "median")


#: The shipped file whose values the defaults are (a test holds the two together).
RECOMMENDED_FILE = "fit-paper.toml"

#: The lift-equation regressor of the recommended design: W n_z / qbar in klb/psf, with the
#: FMS gross weight (the weight the aircraft knows).
_CLS = {"cls_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"}

#: Paper Table 1 (landing regime): every field :meth:`FitConfig.paper_table1` sets.
PAPER_TABLE1: dict[str, Any] = {
    "target": "alpha_vane_deg", "inputs": PAPER_INPUTS, "ny": 0, "nu": 1, "delay": 0,
    "degree": 2, "constant": True, "selection": "sdc", "alpha": 0.2, "beta": 0.8,
    "max_terms": 22, "stop": "max_terms", "threshold": 0.0, "sdc_parameters": "flight",
    "scheduling": {"ax_g": 1, "tas_kt": 2}, "scheduling_orders": "fixed", "estimator": "ols",
    "flight_offsets": "shared", "rank_tol": 1e-9, "cv_folds": 5, "terms": (), "derived": {},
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
        (:class:`aoa_vs.runtime.calibration.CalibrationDesign`); when given, the fit also
        learns the calibration's figures and the model file records them. ``{}``: none.
    """

    target: str = "alpha_true_deg"
    inputs: tuple[str, ...] = ("cls_norm", "elevator_deg", "stabilizer_deg", "q_dps", "ax_g")
    ny: int = 0
    nu: int | dict[str, int] = field(default_factory=lambda: {"cls_norm": 15, "ax_g": 5})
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
    scheduling: dict[str, int] = field(default_factory=lambda: {"tas_kt": 1})
    scheduling_orders: str = "fixed"
    estimator: str = "ols"
    flight_offsets: str = "shared"
    rank_tol: float = 1e-9
    cv_folds: int = 5
    terms: tuple[str, ...] = ()
    derived: dict[str, str] = field(default_factory=lambda: dict(_CLS))
    calibration: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def paper_table1(cls, **changes: Any) -> FitConfig:
        """The paper's Table-1 configuration (landing regime), with ``changes`` applied."""
        return cls(**{**PAPER_TABLE1, **changes})

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "inputs", tuple(self.inputs))
        set_(self, "terms", tuple(self.terms))
        if isinstance(self.nu, Mapping):
            set_(self, "nu", dict(self.nu))
        if isinstance(self.delay, Mapping):
            set_(self, "delay", dict(self.delay))
        set_(self, "scheduling", dict(self.scheduling))
        set_(self, "derived", dict(self.derived))
        if self.calibration:
            from ..runtime.calibration import parse_design

            set_(self, "calibration", parse_design(self.calibration))
        _validate(self)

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
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise ConfigError(f"unknown fit configuration key(s): {', '.join(unknown)}")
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
        """Build from a mapping (a parsed TOML file); errors name ``source`` and the key."""
        if "fit" in d and isinstance(d["fit"], Mapping) and len(d) == 1:
            d = d["fit"]
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ConfigError(
                f"{source}: unknown key(s) {', '.join(unknown)} (known: {', '.join(names)})"
            )
        kwargs: dict[str, Any] = {}
        for key, value in d.items():
            kwargs[key] = _coerce(key, value, source)
        try:
            return cls(**kwargs)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> FitConfig:
        """Read a fit configuration file (see ``aoa_vs/ident/default_fit.toml``)."""
        path = Path(path)
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"{path}: no such fit configuration file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}: cannot read ({exc})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        return cls.from_dict(raw, str(path))


_INT_KEYS = ("ny", "degree", "max_terms", "cv_folds")
_FLOAT_KEYS = ("alpha", "beta", "threshold", "rank_tol")
_STR_KEYS = ("target", "selection", "stop", "scheduling_orders", "estimator", "sdc_parameters",
            "flight_offsets")


def _coerce(key: str, value: Any, source: str) -> Any:
    def bad(expected: str) -> ConfigError:
        return ConfigError(f"{source}: key {key!r} must be {expected}, got {value!r}")

    if key in _INT_KEYS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
        return value
    if key in _FLOAT_KEYS:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad("a number")
        return float(value)
    if key in _STR_KEYS:
        if not isinstance(value, str):
            raise bad("a string")
        return value
    if key == "constant":
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if key in ("inputs", "terms"):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad("a list of strings")
        return tuple(value)
    if key in ("nu", "delay"):
        if isinstance(value, Mapping):
            for k, v in value.items():
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ConfigError(f"{source}: key '{key}.{k}' must be an integer, got {v!r}")
            return dict(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer or a table input -> integer")
        return value
    if key == "calibration":
        from ..runtime.calibration import parse_design

        return parse_design(value, source)
    if key == "derived":
        if not isinstance(value, Mapping) or not all(isinstance(v, str) for v in value.values()):
            raise bad("a table name -> expression string")
        return dict(value)
    if key == "scheduling":
        if not isinstance(value, Mapping):
            raise bad("a table signal -> order")
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(f"{source}: key 'scheduling.{k}' must be an integer, got {v!r}")
        return dict(value)
    return value  # pragma: no cover - every field is handled above


def parsed_derived(derived: Mapping[str, str]) -> dict[str, Any]:
    """Parsed expressions of the derived signals (:class:`ConfigError` naming the key)."""
    if not derived:
        return {}
    from ..ingest.expr import parse_expression

    out = {}
    for name, text in derived.items():
        expr = parse_expression(text, f"key 'derived.{name}'")
        bad = [c for c in expr.channels if not isinstance(c, str) or c in derived]
        if bad:
            raise ConfigError(f"key 'derived.{name}': refers to {bad[0]!r} (use data column "
                              "names; derived signals cannot use each other)")
        out[name] = expr
    return out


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
    def need(ok: bool, key: str, what: str) -> None:
        if not ok:
            raise ConfigError(f"key {key!r} {what}, got {getattr(c, key.split('.')[0])!r}")

    for col in (c.target, *c.inputs, *c.scheduling, *c.derived):
        try:
            unit_of(col)
        except DataError:
            raise ConfigError(f"column {col!r} has no unit suffix (key 'target', 'inputs' "
                              "or 'scheduling')") from None
    need(len(c.inputs) > 0, "inputs", "must name at least one column")
    need(len(set(c.inputs)) == len(c.inputs), "inputs", "must not repeat a column")
    need(c.target not in c.inputs, "inputs", "must not contain the target")
    need(c.target not in c.scheduling, "scheduling", "must not contain the target")
    need(0 <= c.ny <= 10, "ny", "must be in 0..10")
    for key in ("nu", "delay"):
        v = getattr(c, key)
        vals = [v] if isinstance(v, int) else list(v.values())
        need(all(0 <= x <= 50 for x in vals), key, "must be in 0..50")
        if isinstance(v, dict):
            extra = sorted(set(v) - set(c.inputs))
            if extra:
                raise ConfigError(f"key {key!r} names column(s) not in 'inputs': "
                                  f"{', '.join(extra)}")
    need(1 <= c.degree <= 4, "degree", "must be in 1..4")
    need(c.selection in SELECTIONS, "selection", f"must be one of {', '.join(SELECTIONS)}")
    need(c.stop in STOPS, "stop", f"must be one of {', '.join(STOPS)}")
    need(c.selection != "fp-sdc" or c.ny == 0, "selection",
         "= 'fp-sdc' needs ny = 0 (its simulation error is the one-step error; with output "
         "lags use 'fp-err')")
    need(c.sdc_parameters in ("flight", "pooled"), "sdc_parameters",
         "must be 'flight' or 'pooled'")
    need(c.estimator in ESTIMATORS, "estimator", f"must be one of {', '.join(ESTIMATORS)}")
    need(c.flight_offsets in OFFSETS, "flight_offsets", f"must be one of {', '.join(OFFSETS)}")
    need(c.flight_offsets == "shared" or c.constant, "flight_offsets",
         "= 'median' needs the constant regressor (constant = true)")
    need(c.scheduling_orders in ORDER_CHOICES, "scheduling_orders",
         f"must be one of {', '.join(ORDER_CHOICES)}")
    need(c.alpha >= 0 and c.beta >= 0 and c.alpha + c.beta > 0, "alpha",
         "and 'beta' must be >= 0 and not both 0")
    need(c.max_terms >= 1, "max_terms", "must be >= 1")
    need(c.threshold >= 0, "threshold", "must be >= 0")
    need(all(0 <= r <= 6 for r in c.scheduling.values()), "scheduling", "orders must be in 0..6")
    need(0 < c.rank_tol < 1, "rank_tol", "must be in (0, 1)")
    need(c.cv_folds >= 2, "cv_folds", "must be >= 2")
    need(len(set(c.terms)) == len(c.terms), "terms", "must not repeat a regressor")
    need(c.target not in c.derived, "target", "must be a data column, not a derived signal")
    parsed_derived(c.derived)
