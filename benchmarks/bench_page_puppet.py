"""The PuppetTool through a real page: GRID clips as Chromium's fake camera, the ICT face following them.

Run:  python benchmarks/bench_page_puppet.py [--clips bbaf2n lwbsza] [--rigs ict15 ict53] [--frames 150]

For each clip of ``$SKETCHRIG_DATA/grid/`` and each rig (ICT-15: the
mouth's fifteen shapes; ICT-53: all of them; the skin mesh, 11,248
vertices) it writes the clip as a 320 x 240 ``.y4m``, serves
``tests/browser_app/puppet.ipynb`` with Voila as ``sketchrig demo`` does,
opens it in Chromium with the fake camera playing the clip (looped, 25
fps), presses *Start*, lets 25 posed frames warm up and then reads, over
``--frames`` more:

* frames posed a second in the kernel; frames the page dropped because the
  last was not yet taken up, and frames the camera presented that the
  page, busy, never saw (of all it captured);
* latency from a frame's capture to its mesh on the page (the page's
  clock: the camera's capture time to the "shown" report the kernel sends
  once the page applied that frame's mesh), median and 95th percentile;
  meshes shown (the viewport sends the newest once the page drew the last);
* where capture to acknowledgement goes (the camera to the page's frame
  callback, held while the last frame was in flight, encoding, the
  websocket both ways);
* the correlation of the face's lip gap, posed live in the page, with
  ``animate_video`` of the same clip offline (each posed frame matched to
  the clip's frame by its thumbnail).

Software WebGL (SwiftShader) shares the machine's two cores with the
kernel and Voila. Results are printed and written to
``artifacts/browser/bench_page_puppet.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from browser_support import (  # noqa: E402
    chromium_page,
    fake_camera_args,
    missing_requirements,
    read_state,
    voila_server,
    wait_for,
    write_y4m,
)
from puppet_figures import figures, follow, offline_agreement  # noqa: E402

RIGS = {"ict15": "ict15", "ict53": "all"}


def run(clip, rig, frames, folder) -> dict:
    """One clip through the page with one rig: the figures of :func:`puppet_figures.figures` and the agreement."""
    camera = folder / f"{clip.stem}.y4m"
    if not camera.exists():
        write_y4m(clip, camera, size=(320, 240))
    state_path = folder / f"{clip.stem}-{rig}.json"
    with voila_server(state_path, notebook="puppet.ipynb", timeout=180,
                      extra_env={"SKETCHRIG_BROWSER_SHAPES": RIGS[rig]}) as url, \
            chromium_page(args=fake_camera_args(camera)) as page:
        page.goto(url)
        page.get_by_role("button", name="Start").wait_for(timeout=180_000)
        wait_for(lambda: read_state(state_path), 60, "the kernel's first state")
        state, lines = follow(page, state_path, frames, timeout=300)
        measured = figures(state, lines, len(page.evaluate("window.__uploads")))
        page.get_by_role("button", name="Stop").click()
    measured["lip_gap_r_offline"] = offline_agreement(lines, camera, clip, state["names"])
    return dict(measured, clip=clip.stem, rig=rig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="*", default=None, help="GRID clip names (all by default)")
    parser.add_argument("--rigs", nargs="*", default=list(RIGS), choices=list(RIGS))
    parser.add_argument("--frames", type=int, default=150, help="frames read after the warm-up (150)")
    args = parser.parse_args()
    reason = missing_requirements()
    if reason or not os.environ.get("SKETCHRIG_DATA"):
        sys.exit(f"cannot run: {reason or 'SKETCHRIG_DATA is unset (the GRID clips and the ICT face)'}")
    grid = Path(os.environ["SKETCHRIG_DATA"]) / "grid"
    clips = [grid / f"{name}.mpg" for name in args.clips] if args.clips else sorted(grid.glob("*.mpg"))
    print("| clip | rig | posed/s | dropped, missed / captured | capture to mesh median / p95 ms | meshes shown | "
          "camera, wait, encode, trip ms | kernel ms | r offline | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for clip in clips:
            for rig in args.rigs:
                row = run(clip, rig, args.frames, Path(tmp))
                rows.append(row)
                stages = ", ".join(f"{row['capture_to_ack_stages_ms'].get(key, 0):.0f}"
                                   for key in ("camera", "wait", "encode", "trip"))
                captured = row["frames_sent"] + row["frames_dropped"] + row["frames_missed"]
                print(f"| {row['clip']} | {rig} | {row['frames_posed_a_second']:.1f} | {row['frames_dropped']}, "
                      f"{row['frames_missed']} / {captured} | {row['capture_to_mesh_median_ms']:.0f} / "
                      f"{row['capture_to_mesh_p95_ms']:.0f} | {row['meshes_shown']} | {stages} | "
                      f"{row['kernel_ms_median']:.1f} | {row['lip_gap_r_offline']:.3f} | {row['load_average']:.1f} |",
                      flush=True)
    out = ROOT / "artifacts" / "browser"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_page_puppet.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
