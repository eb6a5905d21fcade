"""Jitter against fit: the artist prior's damped-SVD ridge (``ArtistPrior.damping``) at a few strengths.

Run from the repository root (ICT-15 and ICT-53 need SKETCHRIG_DATA)::

    python benchmarks/bench_jitter_tradeoff.py
    python benchmarks/bench_jitter_tradeoff.py --only demo

The strokes, the jitter (largest |dx| when every stroke moves rigidly by
0.5 px in a random direction, from the same start pose) and the other
figures are exactly :mod:`bench_person_strokes`'s (its ``make_cases`` and
``measure``); each row is one ``ArtistPrior`` on the same strokes.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import bench_person_strokes as person  # noqa: E402

from sketchrig_nb.posing.prior import ArtistPrior  # noqa: E402

SETTINGS = {
    "default (damping 0)": {},
    "damping 0.03": {"damping": 0.03},
    "damping 0.1": {"damping": 0.1},
    "damping 0.11": {"damping": 0.11},
    "damping 0.2": {"damping": 0.2},
    "damping 0.3": {"damping": 0.3},
}


def report(name, rig, camera, lines, cases):
    print(f"\n### {name}: {rig.n_params} shapes, {len(cases)} poses\n")
    print("| prior | jitter median / max | poses > 0.05 | fit px median / p90 | shapes median / max | "
          "opposing | far px median / max | time ms median |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, options in SETTINGS.items():
        r = person.measure(rig, camera, lines, cases, {"prior": ArtistPrior(**options)})
        print(f"| {label} | {np.median(r['jitter']):.3f} / {r['jitter'].max():.3f} | "
              f"{int((r['jitter'] > 0.05).sum())} | {np.median(r['fit']):.2f} / {np.percentile(r['fit'], 90):.2f} | "
              f"{np.median(r['shapes']):.0f} / {r['shapes'].max()} | {int(r['opposing'].sum())} | "
              f"{np.median(r['far']):.2f} / "
              f"{r['far'].max():.2f} | {np.median(r['time']) * 1e3:.1f} |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", choices=("demo", "ict15", "ict53"), action="append")
    args = parser.parse_args()
    for title, rig, camera, lines in person.selected_rigs(set(args.only or ("demo", "ict15", "ict53"))):
        report(title, rig, camera, lines, person.make_cases(rig, camera, lines, 5, 0))


if __name__ == "__main__":
    main()
