"""Many clips (video/batch.py): one folder a clip, failures reported, a dask cluster gives the serial animations."""
import json
import time
from pathlib import Path

import numpy as np
import pytest

from sketchrig_nb import cli
from sketchrig_nb.video import Animation
from sketchrig_nb.video.batch import animate_clips, clip_folders

CLIPS = ("bbaf2n", "lwbsza", "swiz3n")
FRAMES = 20


def test_clip_folders_tell_repeated_names_apart():
    assert clip_folders(["a/bbaf2n.mpg", "b/lwbsza.mpg"]) == ["bbaf2n", "lwbsza"]
    assert clip_folders(["/d/s1/bbaf2n.mpg", "/d/s2/bbaf2n.mpg"]) == ["s1_bbaf2n", "s2_bbaf2n"]
    names = clip_folders(["x/a.mpg", "x/a.avi"])
    assert len(set(names)) == 2


def test_every_clip_that_fails_is_reported_from_an_executor(demo_rig, tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(2) as pool:
        results = animate_clips([tmp_path / "a.mpg", tmp_path / "b.mpg"], demo_rig, tmp_path / "out",
                                executor=pool, landmark_vertices=np.arange(68))
    assert [r.video for r in results] == [str(tmp_path / "a.mpg"), str(tmp_path / "b.mpg")]
    assert all(not r.ok and "no video file" in r.error for r in results)
    assert not (tmp_path / "out").exists()


def test_options_that_belong_to_one_clip_are_refused(demo_rig, tmp_path):
    with pytest.raises(TypeError, match="landmarks= belongs to one clip"):
        animate_clips(["a.mpg"], demo_rig, tmp_path, landmarks=np.zeros((1, 68, 2)))
    with pytest.raises(ValueError, match="at least one clip"):
        animate_clips([], demo_rig, tmp_path)


def grid_clips():
    from sketchrig_nb.datasets import grid_path
    from sketchrig_nb.video import detector_available
    folder = grid_path()
    if folder is None or not all((folder / f"{n}.mpg").exists() for n in CLIPS):
        pytest.skip(f"SKETCHRIG_DATA does not point at a folder holding grid/{{{','.join(CLIPS)}}}.mpg")
    if not detector_available():
        pytest.skip('the face-landmark detector is not installed (pip install -e ".[video]")')
    return [folder / f"{n}.mpg" for n in CLIPS]


@pytest.fixture(scope="module")
def ict15():
    from sketchrig_nb.datasets import ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import ICT_VIDEO_FIFTEEN
    if ict_facekit_path() is None:
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding ict-facekit/")
    return load_ict_facekit(ict_facekit_path(), list(ICT_VIDEO_FIFTEEN))


@pytest.mark.data
def test_a_failing_clip_is_reported_and_the_others_are_written(ict15, tmp_path):
    clip = grid_clips()[0]
    results = animate_clips([tmp_path / "missing.mpg", clip], ict15, tmp_path / "out", max_frames=8)
    missing, done = results
    assert not missing.ok and missing.animation is None and missing.files == []
    assert "no video file" in missing.error and "\n" not in missing.error
    assert done.ok and done.out == tmp_path / "out" / "bbaf2n"
    assert sorted(p.name for p in done.files) == ["bbaf2n.csv", "bbaf2n.glb", "bbaf2n.json", "bbaf2n.npz"]
    assert np.array_equal(Animation.load(done.out / "bbaf2n").x, done.animation.x)
    assert done.animation.n_frames == 8


def _workers():
    """Live worker processes under this one (multiprocessing's resource tracker, which outlives any pool, aside)."""
    import psutil
    alive = []
    for child in psutil.Process().children(recursive=True):
        try:
            if child.is_running() and "resource_tracker" not in " ".join(child.cmdline()):
                alive.append(child.pid)
        except psutil.NoSuchProcess:
            pass
    return set(alive)


@pytest.mark.data
def test_a_dask_local_cluster_gives_the_serial_animations(ict15, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                                            "(pip install -e '.[dask]')")
    clips = grid_clips()
    start = time.perf_counter()
    serial = animate_clips(clips, ict15, tmp_path / "serial", max_frames=FRAMES)
    serial_seconds = time.perf_counter() - start
    before = _workers()
    local = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with local as cluster, distributed.Client(cluster) as client:
        start = time.perf_counter()
        remote = animate_clips(clips, ict15, tmp_path / "dask", executor=client.get_executor(), max_frames=FRAMES)
        dask_seconds = time.perf_counter() - start
        # The command line, on the same cluster: one folder a clip under --out.
        code = cli.main(["animate", *map(str, clips), "--rig", "ict", "--shapes", "ict15", "--max-frames",
                         str(FRAMES), "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "cli")])
        assert code == 0
        workers = _workers() - before
        assert len(workers) >= 2
    # Same numbers: every worker runs the same compiled kernels (numba's cache) on the same CPU, one clip
    # a task with no frame chunking, so each clip's arithmetic is the serial run's, in the same order.
    for one, other in zip(serial, remote):
        assert one.ok and other.ok, (one.error, other.error)
        assert np.array_equal(one.animation.x, other.animation.x), one.video
        assert one.animation.n_frames == FRAMES
        from_cli = Animation.load(tmp_path / "cli" / Path(one.video).stem / Path(one.video).stem)
        assert np.array_equal(from_cli.x, one.animation.x)
    deadline = time.monotonic() + 10
    while _workers() & workers and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _workers() & workers, "the cluster's worker processes outlived it"
    record = {"clips": list(CLIPS), "frames": FRAMES, "serial_s": serial_seconds, "dask_s": dask_seconds,
              "per_clip_s": [r.seconds for r in remote]}
    print(json.dumps(record))


def test_the_command_line_refuses_curves_with_several_clips(tmp_path, capsys):
    curves = tmp_path / "curves.json"
    curves.write_text(json.dumps({"lip": {"video": [[1, 1], [9, 1]], "mesh": [[300, 300], [340, 300]]}}))
    code = cli.main(["animate", "a.mpg", "b.mpg", "--rig", "ict", "--curves", str(curves)])
    assert code == 2
    assert "--curves holds curves drawn on one clip" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_one_sentence(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install -e '.[dask]')")
    from sketchrig_nb.cli import clips
    monkeypatch.setattr(clips, "CONNECT_SECONDS", 1)
    monkeypatch.setattr(clips, "_animate_rig", lambda args: (None, None))
    code = cli.main(["animate", "a.mpg", "--rig", "ict", "--scheduler", "tcp://127.0.0.1:9",
                     "--out", str(tmp_path / "out")])
    assert code == 2
    message = capsys.readouterr().err
    assert "cannot reach the dask scheduler at tcp://127.0.0.1:9" in message and message.count("\n") == 1
