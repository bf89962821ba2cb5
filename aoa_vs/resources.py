"""Where the shipped aircraft, scenarios, mappings and fit configurations are found.

The repository keeps them in its top-level folders ``aircraft/``, ``scenarios/`` and
``mappings/``; the wheel carries the same folders as package data under ``aoa_vs.shipped``
(``pyproject.toml`` maps them there), found through :mod:`importlib.resources`. A source
checkout or an editable install has no ``aoa_vs.shipped`` package and reads the repository's
folders, so both routes see the same files.

Shipped files are addressable by name (``landing`` is ``scenarios/landing.toml``, the fit
configuration ``paper-table1`` is ``scenarios/fit-paper-table1.toml``, the mapping ``attas`` is
``mappings/attas.toml``); anything that looks like a path (it exists, or has a suffix or a
directory part) is taken as one.

A user's own aircraft folders (JSBSim models next to their ``<name>.toml`` descriptions) come
first in the search: :data:`AIRCRAFT_PATH_ENV` (``os.pathsep``-separated) and the ``--aircraft-dir``
option of ``aoa-vs generate``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from .errors import ConfigError

KINDS = ("aircraft", "scenarios", "mappings")

#: Environment variable naming extra aircraft folders, searched before the shipped one.
AIRCRAFT_PATH_ENV = "AOA_VS_AIRCRAFT_PATH"

#: Prefix of fit-configuration files among the shipped scenarios.
FIT_PREFIX = "fit-"

_PACKAGE, _SHIPPED = "aoa_vs", "shipped"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def shipped_dir(kind: str) -> Path:
    """The folder of shipped files of one kind.

    Parameters
    ----------
    kind : {"aircraft", "scenarios", "mappings"}
        Which folder.

    Returns
    -------
    pathlib.Path
        The wheel's ``aoa_vs/shipped/<kind>`` when installed, else the repository's ``<kind>/``.

    Raises
    ------
    ValueError
        For an unknown ``kind``.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; one of {', '.join(KINDS)}")
    # An installed wheel unpacks the package on disk (JSBSim and the readers need real files).
    packaged = Path(str(resources.files(_PACKAGE))) / _SHIPPED / kind
    if packaged.is_dir():
        return packaged
    return _SOURCE_ROOT / kind  # a source checkout or an editable install


def aircraft_dirs(extra: Sequence[str | os.PathLike] = ()) -> tuple[Path, ...]:
    """Aircraft folders in search order.

    Parameters
    ----------
    extra : sequence of path-like
        The user's folders (``--aircraft-dir``), searched first.

    Returns
    -------
    tuple of pathlib.Path
        ``extra``, then the folders of :data:`AIRCRAFT_PATH_ENV`, then the shipped folder.

    Raises
    ------
    ConfigError
        When a given folder is not a directory.
    """
    env = [p for p in os.environ.get(AIRCRAFT_PATH_ENV, "").split(os.pathsep) if p]
    dirs = [Path(p) for p in (*extra, *env)]
    for d in dirs:
        if not d.is_dir():
            raise ConfigError(f"aircraft folder {d}: not a directory")
    return (*dirs, shipped_dir("aircraft"))


def _looks_like_path(text: str) -> bool:
    p = Path(text)
    # A folder of the same name in the working directory (a delivery called ``citation/``)
    # does not hide the shipped file: only an existing file counts as a bare-name path.
    return p.is_file() or bool(p.suffix) or len(p.parts) > 1


def _names(folder: Path, prefix: str = "", exclude_prefix: str | None = None) -> list[str]:
    out = []
    for p in sorted(folder.glob(f"{prefix}*.toml")):
        if exclude_prefix and p.name.startswith(exclude_prefix):
            continue
        out.append(p.stem[len(prefix):])
    return out


def _resolve(text: str | os.PathLike, kind: str, what: str, prefix: str = "",
             exclude_prefix: str | None = None) -> Path:
    text = os.fspath(text)
    if _looks_like_path(text):
        return Path(text)
    folder = shipped_dir(kind)
    path = folder / f"{prefix}{text}.toml"
    if not path.is_file():
        known = ", ".join(_names(folder, prefix, exclude_prefix)) or "none"
        raise ConfigError(f"unknown {what} {text!r} (a file path, or one of: {known})")
    return path


def scenario_path(name_or_path: str | os.PathLike) -> Path:
    """A scenario file by path or by shipped name.

    Parameters
    ----------
    name_or_path : str or path-like
        ``landing`` (the shipped ``scenarios/landing.toml``) or a file path.

    Returns
    -------
    pathlib.Path
        The file; a path is returned as given (its reader reports a missing file).

    Raises
    ------
    ConfigError
        For an unknown name, listing the shipped ones.
    """
    return _resolve(name_or_path, "scenarios", "scenario", exclude_prefix=FIT_PREFIX)


def fit_config_path(name_or_path: str | os.PathLike) -> Path:
    """A fit configuration by path or by shipped name, as :func:`scenario_path`.

    ``paper`` or ``paper-table1`` name ``scenarios/fit-<name>.toml``.
    """
    return _resolve(name_or_path, "scenarios", "fit configuration", prefix=FIT_PREFIX)


def mapping_path(name_or_path: str | os.PathLike) -> Path:
    """A channel mapping for ``aoa-vs import`` by path or by shipped name, as
    :func:`scenario_path`.

    ``attas`` or ``citation`` name ``mappings/<name>.toml``.
    """
    return _resolve(name_or_path, "mappings", "mapping")


def shipped_names(kind: str) -> list[str]:
    """Names of the shipped files of one kind.

    Parameters
    ----------
    kind : {"aircraft", "scenarios", "mappings", "fit"}
        ``fit`` lists the fit configurations, ``scenarios`` the campaigns without them.

    Returns
    -------
    list of str
        Sorted names, as the commands accept them.
    """
    if kind == "fit":
        return _names(shipped_dir("scenarios"), FIT_PREFIX)
    if kind == "scenarios":
        return _names(shipped_dir(kind), exclude_prefix=FIT_PREFIX)
    return _names(shipped_dir(kind))
