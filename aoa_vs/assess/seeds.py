"""The team's seed policy: which seeds are REPORTED and which are for development.

Every study flies a scenario file at its own ``seed`` moved by an offset ``step * k``:

- REPORTED seeds: ``seed + REPORTED_STEP k`` (10000 k), k = 1, 2, ... Run once per design,
  after the design is fixed, and reported (median and worst over the k); ``make paper`` and
  every number the README quotes.
- DEVELOPMENT seeds: ``seed + DEVELOPMENT_STEP k`` (1000 k), k = 0, 1, 2, ... Used while
  designing (k = 0 is the file's own seed). Since ``1000 k = 10000 (k / 10)``, a development k
  that is a multiple of 10 IS a REPORTED seed (k = 10 is REPORTED k = 1), so
  :func:`development_offset` refuses those: designing on a REPORTED seed would leak it.

The module is pure (no files, no flights). A loaded scenario is moved with ``dataclasses.replace``
(:func:`aoa_vs.assess.paper.seeded`); :func:`seeded_toml` moves the seed in a scenario
file's text, for the callers that need the file itself (``bench/bench_realism.py`` edits its
mapping, ``bench/bench_realism_aero.py`` writes it for another tree's parser).
"""

from __future__ import annotations

import re
import tomllib

from ..errors import ConfigError

#: REPORTED seeds are ``seed + REPORTED_STEP * k``, k >= 1.
REPORTED_STEP = 10_000
#: DEVELOPMENT seeds are ``seed + DEVELOPMENT_STEP * k``, k >= 0 and not a multiple of 10.
DEVELOPMENT_STEP = 1_000
#: Development k that are multiples of this are REPORTED seeds.
_REPORTED_EVERY = REPORTED_STEP // DEVELOPMENT_STEP

#: A top-level ``seed = <integer>`` line (top-level keys precede the first ``[table]``).
_SEED_LINE = re.compile(r"^seed[ \t]*=[ \t]*(\d+)", re.M)
_TABLE_HEADER = re.compile(r"^[ \t]*\[", re.M)


def reported_offset(k: int) -> int:
    """The seed offset of REPORTED seed ``k`` (k >= 1; k = 0 would be the file's own seed,
    which is a development seed)."""
    if k < 1:
        raise ConfigError(f"REPORTED seed k = {k}: REPORTED k start at 1 (seed + 10000 k)")
    return REPORTED_STEP * k


def development_offset(k: int) -> int:
    """The seed offset of DEVELOPMENT seed ``k`` (k >= 0, not a multiple of 10 except 0)."""
    if k < 0:
        raise ConfigError(f"development seed k = {k}: development k start at 0 (the file's own)")
    if k and k % _REPORTED_EVERY == 0:
        raise ConfigError(f"development seed k = {k} is the REPORTED seed k = "
                          f"{k // _REPORTED_EVERY} (seed + 1000 k = seed + 10000 k/10): use a k "
                          "that is not a multiple of 10")
    return DEVELOPMENT_STEP * k


def step_offset(step: int, k: int) -> int:
    """The offset of seed ``k`` at ``step``: the policy's checks for its two steps, plain
    ``step * k`` for any other (a user's own experiment)."""
    if step == REPORTED_STEP:
        return reported_offset(k)
    if step == DEVELOPMENT_STEP:
        return development_offset(k)
    return step * k


def parse_ks(text: str, option: str) -> list[int]:
    """The k of a command-line list such as ``"1,2,3"`` or ``"4-7"`` (ranges inclusive, in
    the order given); a ConfigError naming ``option`` for anything else."""
    ks: list[int] = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", item)
        if m is None or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise ConfigError(f"{option} {text!r}: {item!r} is not a k >= 0 or a range a-b "
                              "with a <= b (e.g. 1,2,3 or 4-7)")
        first = int(m.group(1))
        ks += range(first, int(m.group(2) or first) + 1)
    if not ks:
        raise ConfigError(f"{option} {text!r}: no k given (e.g. 1,2,3 or 4-7)")
    return ks


def development_ks(text: str, option: str) -> list[int]:
    """:func:`parse_ks`, refusing the k that are not development seeds (naming ``option``)."""
    ks = parse_ks(text, option)
    for k in ks:
        try:
            development_offset(k)
        except ConfigError as exc:
            raise ConfigError(f"{option} {text!r}: {exc}") from None
    return ks


def seeded_toml(text: str, offset: int, source: str) -> str:
    """A scenario file's ``text`` with its top-level ``seed`` moved by ``offset``, every other
    byte kept (comments too, so a copy written for another tree's parser stays that file).

    ``offset = 0`` returns ``text`` unchanged. The moved text is parsed back to check that
    it is the seed that moved (a ConfigError naming ``source`` otherwise).
    """
    if offset == 0:
        return text
    header = _TABLE_HEADER.search(text)
    m = _SEED_LINE.search(text, 0, header.start() if header else len(text))
    if m is None:
        raise ConfigError(f"{source}: no top-level line 'seed = <integer>' to move by {offset}")
    moved = f"{text[:m.start(1)]}{int(m.group(1)) + offset}{text[m.end(1):]}"
    try:
        before, after = tomllib.loads(text).get("seed"), tomllib.loads(moved).get("seed")
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML ({exc})") from None
    if not isinstance(before, int) or after != before + offset:
        raise ConfigError(f"{source}: the line {m.group(0)!r} is not the top-level seed")
    return moved
