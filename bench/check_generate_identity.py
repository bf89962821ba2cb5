"""Same scenario and seed -> same bytes, across code versions: `aoa-vs generate` of a set of
small campaigns by the code of a git revision (a temporary worktree) and by this checkout's,
compared file by file (every flight file and the manifest).

    python bench/check_generate_identity.py --ref main          # exit 1 on any difference
    python bench/check_generate_identity.py --ref main --ignore-meta-key aircraft_sha256

``--ignore-meta-key KEY`` (repeatable) is for a change that adds or changes a metadata key on
purpose: a flight file whose bytes differ counts as the same when its data columns are equal
and its decoded metadata is, ``extra.KEY`` left out; the manifest, when its table is equal
with the column ``KEY`` left out. Such files are listed as "same but KEY" in the summary.

The campaigns cover what the flight loop and the writers branch on: the realistic and the
ideal chain, noise-free sensors, no / light / moderate / severe turbulence, Tustin and Milspec
forms, flight-path and wind gust axes, vane faults, the three regimes, and the three aircraft
(slats or not, two or four engines). This checkout's code runs with 2 jobs, the revision's
with 1, so the comparison also covers the order in which flights are flown. Development seeds
only (scenario seed + 1000 k).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent

#: (shipped scenario, seed offset, split sizes {split: (flights, duration_s)}, overrides)
CASES: list[tuple[str, int, dict[str, tuple[int, float]], dict]] = [
    ("demo", 1000, {"structure": (2, 20.0), "validation": (2, 20.0)}, {}),
    ("takeoff", 1000, {"estimation": (2, 20.0)}, {}),
    ("clean-severe", 2000, {"validation": (2, 20.0)}, {}),
    ("faults-landing", 1000, {"estimation": (1, 20.0), "validation": (4, 30.0)},
     {"faults": {"onset_s": [5.0, 20.0]}}),
    ("landing", 3000, {"validation": (2, 20.0)},
     {"chain": {"preset": "ideal"}, "turbulence": {"level": "moderate", "model": "milspec",
                                                   "axes": "wind"}}),
    ("landing", 2000, {"validation": (2, 20.0)},
     {"sensors": {"mode": "noise-free"}, "turbulence": {"level": "none"}}),
    ("fokker100-landing", 1000, {"validation": (2, 20.0)}, {}),
    ("737-clean", 1000, {"validation": (2, 20.0)}, {}),
]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def to_toml(doc: dict, prefix: str = "") -> str:
    """A TOML text of ``doc`` (scalars and arrays first, then the tables)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            out += f"\n[{name}]\n" + to_toml(v, name + ".")
    return out


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out.get(k, {}), v) if isinstance(v, dict) else v
    return out


def write_cases(folder: Path) -> list[Path]:
    files = []
    for i, (name, offset, splits, over) in enumerate(CASES):
        doc = tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text())
        doc["seed"] = doc["seed"] + offset
        doc["splits"] = {s: {"flights": n, "duration_s": d} for s, (n, d) in splits.items()}
        doc = _merge(doc, over)
        # One regime per output folder: each case gets its own.
        path = folder / f"case{i}-{name}.toml"
        path.write_text(to_toml(doc))
        files.append(path)
    return files


def generate(code_root: Path, scenario: Path, out: Path, jobs: int) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(code_root)}
    # Run from a neutral folder: the current directory comes first on sys.path.
    probe = subprocess.run([sys.executable, "-c", "import aoa_vs; print(aoa_vs.__file__)"],
                           env=env, cwd=out.parent, capture_output=True, text=True,
                           check=True).stdout.strip()
    if not probe.startswith(str(code_root)):
        raise SystemExit(f"{code_root}: imports {probe}, not its own aoa_vs")
    subprocess.run([sys.executable, "-m", "aoa_vs", "generate", str(scenario), "--out",
                    str(out), "--jobs", str(jobs)], env=env, cwd=out.parent, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def compare(a: Path, b: Path, ignore: Sequence[str] = ()) -> tuple[list[str], list[str]]:
    """(files that differ, files whose bytes differ only by the ``ignore`` metadata keys)."""
    fa = sorted(p.relative_to(a) for p in a.rglob("*.parquet"))
    fb = sorted(p.relative_to(b) for p in b.rglob("*.parquet"))
    if fa != fb:
        return [f"file lists differ: {sorted(set(fa) ^ set(fb))}"], []
    other = [p for p in fa if not filecmp.cmp(a / p, b / p, shallow=False)]
    if not ignore:
        return [str(p) for p in other], []
    same = [p for p in other if _same_but(a / p, b / p, ignore)]
    return [str(p) for p in other if p not in same], [str(p) for p in same]


def _same_but(a: Path, b: Path, ignore: Sequence[str]) -> bool:
    """Equal data columns (NaN where NaN) and metadata, the ``ignore`` keys left out?"""
    (da, ma), (db, mb) = _without(a, ignore), _without(b, ignore)
    return ma == mb and da.equals(db)


def _without(path: Path, ignore: Sequence[str]) -> tuple[pd.DataFrame, dict]:
    """A Parquet file's data columns and metadata, the ``ignore`` keys left out: a flight's
    ``extra.KEY`` in its decoded ``aoa_vs`` metadata, the manifest's column ``KEY``."""
    table = pq.read_table(path)
    meta = dict(table.schema.metadata or {})
    if b"aoa_vs" in meta:  # a flight
        doc = json.loads(meta[b"aoa_vs"])
        for key in ignore:
            doc.get("extra", {}).pop(key, None)
        meta[b"aoa_vs"] = json.dumps(doc, sort_keys=True).encode()
    else:  # the manifest: pandas' own schema metadata lists the columns, dropped too
        table = table.drop_columns([k for k in ignore if k in table.column_names])
        meta.pop(b"pandas", None)
    return table.replace_schema_metadata(None).to_pandas(), meta


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", default="main", help="git revision to compare with (default main)")
    ap.add_argument("--keep", type=Path, help="keep the campaigns under this folder")
    ap.add_argument("--ignore-meta-key", action="append", default=[], metavar="KEY",
                    help="a flight's extra.KEY and the manifest's column KEY may differ "
                         "(repeatable); every other byte of data and metadata may not")
    args = ap.parse_args()
    ignore = args.ignore_meta_key
    with tempfile.TemporaryDirectory(prefix="aoa-vs-identity-") as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        ref_tree = Path(tmp) / "ref"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(ref_tree),
                        args.ref], check=True, capture_output=True)
        try:
            rev = subprocess.run(["git", "-C", str(ref_tree), "rev-parse", "--short", "HEAD"],
                                 capture_output=True, text=True, check=True).stdout.strip()
            cases = write_cases(work)
            bad = 0
            for case in cases:
                old, new = work / "ref" / case.stem, work / "new" / case.stem
                generate(ref_tree, case, old, jobs=1)
                generate(ROOT, case, new, jobs=2)
                diff, same = compare(old, new, ignore)
                n = len(list(old.rglob("*.parquet")))
                print(f"{case.stem}: {n} files, "
                      + (f"{len(diff)} differ: {diff[:3]}" if diff else
                         f"same but {', '.join(ignore)} in {len(same)}" if same else
                         "identical"))
                bad += bool(diff)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(ref_tree)], check=False, capture_output=True)
    but = f" (but {', '.join(ignore)})" if ignore else ""
    print(f"{'IDENTICAL' + but if not bad else 'DIFFERENT'}: this checkout vs {args.ref} "
          f"({rev})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
