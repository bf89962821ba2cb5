"""Same scenario and seed -> same bytes, across code versions: `aoa-vs generate` of a set of
small campaigns by the code of a git revision (a temporary worktree) and by this checkout's,
compared file by file (every flight file and the manifest).

    python bench/check_generate_identity.py --ref main          # exit 1 on any difference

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
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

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


def compare(a: Path, b: Path) -> list[str]:
    fa = sorted(p.relative_to(a) for p in a.rglob("*.parquet"))
    fb = sorted(p.relative_to(b) for p in b.rglob("*.parquet"))
    if fa != fb:
        return [f"file lists differ: {sorted(set(fa) ^ set(fb))}"]
    return [str(p) for p in fa if not filecmp.cmp(a / p, b / p, shallow=False)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", default="main", help="git revision to compare with (default main)")
    ap.add_argument("--keep", type=Path, help="keep the campaigns under this folder")
    args = ap.parse_args()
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
                diff = compare(old, new)
                n = len(list(old.rglob("*.parquet")))
                print(f"{case.stem}: {n} files, "
                      + ("identical" if not diff else f"{len(diff)} differ: {diff[:3]}"))
                bad += bool(diff)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(ref_tree)], check=False, capture_output=True)
    print(f"{'IDENTICAL' if not bad else 'DIFFERENT'}: this checkout vs {args.ref} ({rev})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
