"""The batch dataset of this checkout equals another checkout's, value for value.

    python benchmarks/check_batch_same.py --compare-src DIR [--copies 1] [--cycles] [--kinetics]

A speed change to the reader, the angles or the batch must not change what the batch
writes. This runs ``process_chunk`` (one worker, in this process, the chunks
``plan_chunks`` gives) over the real-trial archive (``--copies`` hard-linked copies of
every C3D of ``../shared/data``) with this checkout's ``gaitangles`` and with
``DIR/gaitangles_base`` (e.g. ``git archive 0d737b7 src | tar -x -C DIR`` then
``mv DIR/src/gaitangles DIR/gaitangles_base``), reads every Parquet part of both datasets
with pyarrow and compares them: the same part files, each table equal
(``pyarrow.Table.equals``, schema metadata included; NaN-free columns compare by value,
missing angles are nulls), the files byte for byte, and every outcome (status, frames,
gap frames, cycles, warnings, error type and message) equal. ``--kinetics`` adds the
``kinetics/`` tables (``batch --kinetics``). Exit code 1 when anything differs.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))


def run(mod: str, files: list[Path], folder: Path, out: Path, cycles: bool,
        kinetics: bool = False) -> list[Any]:
    batch = importlib.import_module(f"{mod}.batch")
    chunks = batch.plan_chunks([(f, str(f.relative_to(folder))) for f in files], 1)
    outcomes = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for chunk in chunks:
            outcomes += batch.process_chunk(chunk, str(out), "seed", cycles, "fast",
                                            kinetics=kinetics)
    return [dataclasses.astuple(o) for o in outcomes]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--compare-src", type=Path, required=True)
    ap.add_argument("--copies", type=int, default=1)
    ap.add_argument("--cycles", action="store_true")
    ap.add_argument("--kinetics", action="store_true")
    args = ap.parse_args()
    import pyarrow.parquet as pq
    from bench_trial_cost import archive

    sys.path.insert(0, str(args.compare_src))
    folder, files = archive(args.copies)
    problems: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        now_dir, base_dir = Path(tmp) / "now", Path(tmp) / "base"
        now = run("gaitangles", files, folder, now_dir, args.cycles, args.kinetics)
        base = run("gaitangles_base", files, folder, base_dir, args.cycles, args.kinetics)
        if now != base:
            for a, b in zip(now, base, strict=True):
                if a != b:
                    problems.append(f"outcome differs: {a} != {b}")
        parts_now = sorted(p.relative_to(now_dir) for p in now_dir.rglob("*.parquet"))
        parts_base = sorted(p.relative_to(base_dir) for p in base_dir.rglob("*.parquet"))
        if parts_now != parts_base:
            problems.append(f"part files differ: {parts_now} != {parts_base}")
        rows = 0
        for rel in sorted(set(parts_now) & set(parts_base)):
            a, b = pq.read_table(now_dir / rel), pq.read_table(base_dir / rel)
            rows += a.num_rows if rel.parts[0] == "frames" else 0
            if not a.equals(b, check_metadata=True):
                problems.append(f"{rel}: tables differ")
            if (now_dir / rel).read_bytes() != (base_dir / rel).read_bytes():
                problems.append(f"{rel}: files differ byte for byte")
    ok = sum(1 for o in now if o[2] == "ok")
    print(f"{len(files)} trials ({ok} ok), {len(parts_now)} parts, {rows} frame rows: "
          + ("the same" if not problems else f"{len(problems)} differences"))
    for p in problems[:20]:
        print("  " + p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
