"""The ``sketchrig`` command: help, pose end to end, readable errors, the demo server."""
import json
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from browser_support import kernel_processes

from sketchrig_nb import cli, datasets, render
from sketchrig_nb.camera import Camera
from sketchrig_nb.surface import Surface, project_stroke

COMMANDS = ("demo", "export-demo-rig", "pose", "animate")


def run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "sketchrig_nb.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def test_help_for_the_command_and_each_subcommand_exits_0():
    result = run("--help")
    assert result.returncode == 0
    for command in COMMANDS:
        assert command in result.stdout
    for command in COMMANDS:
        result = run(command, "--help")
        assert result.returncode == 0, result.stderr
        assert "usage: sketchrig " + command in result.stdout


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo_rig")
    assert cli.main(["export-demo-rig", str(folder)]) == 0
    return folder


def test_pose_end_to_end_recovers_a_known_pose(demo_files, tmp_path):
    rig = datasets.demo_face()
    camera = Camera.from_dict(json.loads((demo_files / "camera.json").read_text()))
    reference_stroke = np.array(json.loads((demo_files / "reference.json").read_text()))
    # The target: where the reference curve goes at a known pose.
    reference = project_stroke(Surface(rig.rest_vertices, rig.faces), camera, reference_stroke)
    truth = rig.rest.copy()
    truth[rig.names.index("jawOpen")] = 0.6
    target = camera.project(reference.points(rig.deform(truth)))[0]
    (tmp_path / "target.json").write_text(json.dumps(target.tolist()))
    result = run("pose", demo_files / "rig.json", "--reference", demo_files / "reference.json",
                 "--target", tmp_path / "target.json", "--camera", demo_files / "camera.json",
                 "--out", tmp_path / "result")
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "result.json").read_text())
    assert set(record["parameters"]) == set(rig.names)
    assert record["pixel_error"] < 1.0
    assert np.isfinite(record["energy"])
    x = np.array([record["parameters"][n] for n in rig.names])
    moved = camera.project(reference.points(rig.deform(x)))[0]
    assert np.abs(moved - target).max() < 2.0
    # The picture is before | after, as examples/pose_demo.py draws it: the reference (green) on the
    # face at rest where it was sketched, then on the posed face where the target (blue) is.
    from PIL import Image

    image = np.array(Image.open(tmp_path / "result.png").convert("RGB")).astype(int)
    width, height = camera.width, camera.height
    assert image.shape[1] == 2 * width + 4 and image.shape[0] > height

    def colour_near(panel, pixels, colour, radius=2):
        hits = 0
        for x, y in pixels:
            patch = panel[int(y) - radius:int(y) + radius + 1, int(x) - radius:int(x) + radius + 1]
            hits += (np.abs(patch - colour).sum(axis=2) < 120).any()
        return hits / len(pixels)

    before, after = image[:height, :width], image[:height, width + 4:]
    green, blue = np.array(render.REFERENCE_COLOR), np.array(render.TARGET_COLOR)
    rest_pixels = camera.project(reference.points(rig.rest_vertices))[0]
    assert colour_near(before, rest_pixels, green) > 0.8 and colour_near(before, target[1:-1], blue) > 0.8
    # After, the posed curve lies under the target stroke, and nothing green is left where it was at rest.
    assert colour_near(after, moved, blue) > 0.8 and colour_near(after, rest_pixels[2:-2], green) < 0.3


def test_pose_with_the_simplex_solver_and_default_camera(demo_files, tmp_path):
    code = cli.main(["pose", str(demo_files / "rig.json"), "--reference", str(demo_files / "reference.json"),
                     "--target", str(demo_files / "target.json"), "--solver", "simplex",
                     "--out", str(tmp_path / "simplex")])
    assert code == 0
    record = json.loads((tmp_path / "simplex.json").read_text())
    assert record["solver"] == "simplex" and record["pixel_error"] < 5.0
    assert (tmp_path / "simplex.png").is_file()


@pytest.mark.parametrize("problem", ["missing", "not_json", "not_a_stroke", "missing_rig", "off_mesh"])
def test_bad_input_exits_2_with_a_message(demo_files, tmp_path, problem, capsys):
    reference = demo_files / "reference.json"
    rig = demo_files / "rig.json"
    if problem == "missing":
        reference = tmp_path / "nowhere.json"
    elif problem == "not_json":
        reference = tmp_path / "broken.json"
        reference.write_text("[[1, 2], [3")
    elif problem == "not_a_stroke":
        reference = tmp_path / "dot.json"
        reference.write_text(json.dumps([[1, 2, 3]]))
    elif problem == "missing_rig":
        rig = tmp_path / "no_rig.json"
    elif problem == "off_mesh":
        reference = tmp_path / "corner.json"
        reference.write_text(json.dumps([[1, 1], [5, 2], [9, 3]]))
    code = cli.main(["pose", str(rig), "--reference", str(reference), "--target", str(demo_files / "target.json"),
                     "--out", str(tmp_path / "out")])
    assert code == 2
    message = capsys.readouterr().err
    assert message.startswith("sketchrig pose: error: ") and len(message) > 40
    assert not (tmp_path / "out.json").exists()


def test_animate_with_a_missing_video_exits_2(demo_files, tmp_path, capsys):
    curves = tmp_path / "curves.json"
    curves.write_text(json.dumps({"lip": {"video": [[1, 1], [9, 1]], "mesh": [[300, 300], [340, 300]]}}))
    code = cli.main(["animate", str(tmp_path / "none.mpg"), "--rig", str(demo_files / "rig.json"),
                     "--curves", str(curves), "--out", str(tmp_path / "anim")])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_animate_runs_the_video_pipeline(demo_files, tmp_path):
    from sketchrig_nb import video as vid

    rig = datasets.demo_face()
    features = datasets.demo_face_features()
    camera = datasets.demo_camera()
    small = camera.with_size(320, 240)
    poses = np.zeros((6, len(rig.names)))
    poses[:, rig.names.index("jawOpen")] = np.linspace(0, 0.4, 6)
    colours = vid.marked_colors(rig.rest_vertices, features["lower_lip"])
    clip = vid.render_video(rig, small, poses, vertex_colors=colours)
    import cv2
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, (320, 240))
    for frame in clip.frames:
        writer.write(frame)
    writer.release()
    lip = rig.rest_vertices[features["lower_lip"]]
    curves = {"outer_lower_lip": {"video": small.project(lip)[0].tolist(), "mesh": camera.project(lip)[0].tolist()}}
    (tmp_path / "curves.json").write_text(json.dumps(curves))
    result = run("animate", path, "--rig", demo_files / "rig.json", "--curves", tmp_path / "curves.json",
                 "--out", tmp_path / "anim")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "anim.json").is_file() and (tmp_path / "anim.npz").is_file()
    lines = (tmp_path / "anim.csv").read_text().splitlines()
    assert lines[0].startswith("frame,time_s,jawOpen") and len(lines) == 7


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_voila_command_binds_to_localhost():
    command = cli.voila_command(8123)
    assert "--Voila.ip=127.0.0.1" in command and "--port=8123" in command and "--no-browser" in command
    assert cli.demo_notebook().is_file()


def _request(port, path, host, headers=None):
    """(status, headers, body) of a GET to the demo on 127.0.0.1 with the given Host header."""
    import http.client

    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    try:
        connection.request("GET", path, headers={"Host": host, **(headers or {})})
        response = connection.getresponse()
        return response.status, response.headers, response.read()
    finally:
        connection.close()


def _websocket(port, kernel_id, cookie=None):
    """Open the kernel's websocket as a page would; returns "open" or the HTTP status that refused it."""
    import asyncio

    from tornado.httpclient import HTTPClientError, HTTPRequest
    from tornado.websocket import websocket_connect

    async def attempt():
        request = HTTPRequest(f"ws://127.0.0.1:{port}/api/kernels/{kernel_id}/channels",
                              headers={"Cookie": cookie} if cookie else {}, follow_redirects=False)
        try:
            connection = await websocket_connect(request)
        except HTTPClientError as error:
            return error.code
        connection.close()
        return "open"

    return asyncio.run(attempt())


def test_demo_serves_the_app_only_to_local_hosts_and_with_its_token():
    """Issue 26: a foreign Host header gets 403 everywhere; without the printed URL's token no kernel starts."""
    pytest.importorskip("voila", reason="Voila is not installed (pip install 'sketchrig_nb[demo]')")
    import re

    port = _free_port()
    process = subprocess.Popen([sys.executable, "-m", "sketchrig_nb.cli", "demo", "--no-browser", "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        first = process.stdout.readline()
        match = re.search(rf"http://127\.0\.0\.1:{port}/\?token=([\w-]+)", first)
        assert match, first
        url, token = match.group(0), match.group(1)
        local = f"127.0.0.1:{port}"
        deadline = time.monotonic() + 90                     # the event: the server answers
        while time.monotonic() < deadline and process.poll() is None:
            try:
                _request(port, "/voila/static/no-such-file", local)
                break
            except (ConnectionError, OSError):
                time.sleep(0.2)
        # DNS rebinding: whatever the path, and even with the token, a foreign Host is refused.
        for host in (f"evil.example:{port}", "evil.example", f"127.0.0.1.evil.example:{port}",
                     f"localhost.evil.example:{port}", f"0.0.0.0:{port}", f"[::2]:{port}"):
            for path in ("/", f"/?token={token}", "/api/kernels", "/voila/static/voila.js",
                         "/api/kernels/00000000-0000-0000-0000-000000000000/channels"):
                status, _, _ = _request(port, path, host)
                assert status == 403, f"Host {host} {path}: {status}"
        # Local names answer, but without the token only with the way to the login page: no kernel.
        for host in (local, f"localhost:{port}", f"[::1]:{port}", "localhost"):
            for path in ("/", "/?token=wrong"):
                status, headers, _ = _request(port, path, host)
                assert status == 302 and headers["Location"].startswith("/login"), (host, path, status)
        assert not kernel_processes(process.pid), "a page without the token started a kernel"
        # The printed URL opens the app; the browser keeps a cookie for the kernel's websocket.
        with urllib.request.urlopen(url, timeout=120) as response:
            assert response.status == 200
            body = response.read().decode()
            cookie = "; ".join(c.split(";")[0] for c in response.headers.get_all("Set-Cookie") or [])
        assert "<html" in body.lower() and "application/vnd.jupyter.widget-view+json" in body
        kernel_id = re.search(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", body).group(0)
        assert cookie, "the page set no login cookie"
        assert _websocket(port, kernel_id) in (302, 403), "the kernel's websocket opened without the token"
        assert _websocket(port, kernel_id, cookie) == "open"
        assert len(kernel_processes(process.pid)) == 1
        process.terminate()
        process.wait(timeout=30)
        # Voila went with it: nothing answers on the port any more.
        with pytest.raises((urllib.error.URLError, ConnectionError)):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5)
    finally:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_foreign_host_names_are_told_from_local_ones():
    from sketchrig_nb.demo_app.server import is_local_host

    for host in ("127.0.0.1", "127.0.0.1:8866", "localhost", "LOCALHOST:1", "[::1]", "[::1]:8866"):
        assert is_local_host(host), host
    for host in ("", "evil.example", "localhost.evil.example", "127.0.0.1.nip.io", "127.0.0.1:80.evil", "::1",
                 "[::1]evil", "127.0.0.2", "0.0.0.0:8866", "localhost:", "localhost:123456"):
        assert not is_local_host(host), host


def test_demo_options_cull_cap_and_skip_the_cdn():
    options = cli.voila_options(cull_after=40, max_kernels=3)
    assert "--MappingKernelManager.cull_idle_timeout=40" in options
    assert "--MappingKernelManager.cull_interval=10" in options
    assert "--DemoKernelManager.max_kernels=3" in options and "--VoilaConfiguration.template=sketchrig" in options
    assert not any("cull" in option for option in cli.voila_options(cull_after=0))
    environment = cli.voila_environment({"JUPYTER_PATH": "/elsewhere"})
    first, rest = environment["JUPYTER_PATH"].split(os.pathsep, 1)
    assert rest == "/elsewhere"
    template = Path(first) / "voila" / "templates" / "sketchrig"
    assert (template / "index.html.j2").is_file() and (template / "conf.json").is_file()


def test_demo_log_leaves_out_only_the_expected_noise():
    import io

    lines = ["[Voila] Voilà is running at: http://127.0.0.1:8866/\n",
             "[W 2026-12-15 00:40:00.123 Voila] Notebook app.ipynb is not trusted\n",
             "[IPKernelApp] WARNING | Kernel is running over TCP without encryption. All communication ...\n",
             "[W 2026-12-15 00:40:01.000 Voila] Notebook other.ipynb is not trusted\n",
             "Traceback (most recent call last):\n"]
    out = io.StringIO()
    cli._copy_log(iter(lines), out)
    assert out.getvalue() == lines[0] + lines[3] + lines[4]


@pytest.mark.parametrize("damage", ["truncated_npz", "empty_npz", "json_list", "mixed_pair"])
def test_a_corrupt_rig_file_exits_2_with_one_line(demo_files, tmp_path, damage, capsys):
    import shutil

    rig = tmp_path / "rig"
    for suffix in (".json", ".npz"):
        shutil.copy(demo_files / f"rig{suffix}", rig.with_suffix(suffix))
    npz = rig.with_suffix(".npz")
    if damage == "truncated_npz":
        npz.write_bytes(npz.read_bytes()[:1000])
    elif damage == "empty_npz":
        npz.write_bytes(b"")
    elif damage == "json_list":
        rig.with_suffix(".json").write_text("[]")
    else:
        np.savez(npz, neutral=np.zeros((3, 3)))
    code = cli.main(["pose", str(rig.with_suffix(".json")), "--reference", str(demo_files / "reference.json"),
                     "--target", str(demo_files / "target.json"), "--out", str(tmp_path / "out")])
    assert code == 2
    message = capsys.readouterr().err
    assert message.startswith(f"sketchrig pose: error: cannot read the rig {rig}: ")
    assert message.count("\n") == 1 and "Traceback" not in message
    assert ("rig.npz" if damage != "json_list" else "rig.json") in message


def test_export_demo_rig_suggests_the_readme_pose_command(tmp_path, monkeypatch, capsys):
    """The follow-up command printed is the README's, word for word (a newcomer copies either)."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    start = readme.index("sketchrig pose out/rig.json")
    documented = readme[start:readme.index("\n", readme.index("--out", start))]
    documented = " ".join(documented.split("#")[0].replace("\\\n", " ").split())
    monkeypatch.chdir(tmp_path)
    assert cli.main(["export-demo-rig", "out"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()[-1]
    assert " ".join(printed.split()) == documented
