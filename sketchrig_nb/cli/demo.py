"""``sketchrig demo``: the posing and articulation tools served with Voila on 127.0.0.1, kernels culled and capped.

Only loopback ``Host`` headers are answered and the page needs the token of
the URL printed (:mod:`sketchrig_nb.demo_app.server`).
"""
from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

from ._common import UsageError


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def demo_notebook() -> Path:
    """The notebook ``sketchrig demo`` serves (shipped as package data)."""
    return Path(__file__).resolve().parents[1] / "demo_app" / "app.ipynb"


#: Idle seconds after which ``sketchrig demo`` ends a kernel no page is connected to.
CULL_AFTER = 120
#: Most kernels ``sketchrig demo`` keeps at once (each holds the demo face, ~400 MB).
MAX_KERNELS = 4
#: Voila log lines that every load of the packaged demo prints and that ask nothing of the user:
#: the shipped notebook carries no signature (its outputs are made on the spot, so trust has
#: nothing to protect), and the kernel talks to Voila over TCP on 127.0.0.1 only.
EXPECTED_LOG_LINES = (f"Notebook {demo_notebook().name} is not trusted",
                      "Kernel is running over TCP without encryption")


def voila_options(cull_after: float = CULL_AFTER, max_kernels: int = MAX_KERNELS) -> list:
    """Voila options the demo serves with (the browser tests serve their page with them too).

    - bound to 127.0.0.1, without the Notebook 7 lab extension (it errs under Voila);
    - the ``sketchrig`` template (:mod:`sketchrig_nb.demo_app`): no Font Awesome from a CDN;
    - a kernel no page is connected to (a closed tab that sent no shutdown, a bare HTTP GET)
      ends after ``cull_after`` idle seconds, checked every quarter of that (0: never);
    - at most ``max_kernels`` kernels (:class:`sketchrig_nb.demo_app.kernels.DemoKernelManager`);
    - kernel messages sent at once, Nagle's algorithm off (:mod:`sketchrig_nb.demo_app.websocket`: a live
      tool's replies otherwise wait for the browser's delayed TCP acknowledgement).

    Parameters
    ----------
    cull_after : float
        Idle seconds before an unconnected kernel is ended; 0 turns culling off.
    max_kernels : int
        Most kernels at once; 0 means no limit.

    Returns
    -------
    list of str
        Command-line options for ``python -m voila``; the template also needs
        :func:`voila_environment`.
    """
    options = ["--Voila.ip=127.0.0.1", "--VoilaConfiguration.extension_denylist=@jupyter-notebook/lab-extension",
               "--VoilaConfiguration.template=sketchrig",
               "--VoilaConfiguration.multi_kernel_manager_class=sketchrig_nb.demo_app.kernels.DemoKernelManager",
               f"--DemoKernelManager.max_kernels={int(max_kernels)}",
               "--Voila.kernel_websocket_connection_class=sketchrig_nb.demo_app.websocket.NoDelayWebsocketConnection"]
    if cull_after > 0:
        interval = max(1, min(30, int(cull_after // 4)))
        options += [f"--MappingKernelManager.cull_idle_timeout={int(max(1, round(cull_after)))}",
                    f"--MappingKernelManager.cull_interval={interval}"]
    return options


def voila_environment(environ=None) -> dict:
    """The environment Voila runs in: our template folder first on ``JUPYTER_PATH``.

    Parameters
    ----------
    environ : mapping, optional
        The environment to extend; ``os.environ`` by default.

    Returns
    -------
    dict
        A copy of ``environ`` whose ``JUPYTER_PATH`` starts with
        :data:`sketchrig_nb.demo_app.SHARE`, where Voila finds the
        ``sketchrig`` template.
    """
    from ..demo_app import SHARE

    environ = dict(os.environ if environ is None else environ)
    paths = [str(SHARE)] + [p for p in environ.get("JUPYTER_PATH", "").split(os.pathsep) if p]
    environ["JUPYTER_PATH"] = os.pathsep.join(paths)
    return environ


def voila_command(port: int, no_browser: bool = True, cull_after: float = CULL_AFTER,
                  max_kernels: int = MAX_KERNELS) -> list:
    """The Voila command line ``sketchrig demo`` runs, bound to 127.0.0.1 (see :func:`voila_options`).

    It runs :class:`sketchrig_nb.demo_app.server.DemoVoila`: Voila that
    answers only for a loopback ``Host`` and needs the token that
    :func:`cmd_demo` puts in its environment (:data:`~sketchrig_nb.demo_app.server.TOKEN_VARIABLE`).
    """
    command = [sys.executable, "-m", "sketchrig_nb.demo_app.server", str(demo_notebook()), f"--port={int(port)}",
               *voila_options(cull_after, max_kernels)]
    if no_browser:
        command.append("--no-browser")
    return command


#: BLAS thread variables ``sketchrig demo`` sets to 1 for its kernel unless already set.
SINGLE_THREAD_BLAS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def demo_environment() -> dict:
    """The environment of the demo's Voila server and kernel: single-threaded BLAS unless the user chose.

    Posing's matrices are tiny (the 29-shape demo face's full-mesh deform is
    a 29 x 76,000 product): multi-threaded BLAS only adds synchronisation,
    which on a busy 2-core machine made the kernel's side of a live update
    miss a display frame.
    """
    environment = dict(os.environ)
    for name in SINGLE_THREAD_BLAS:
        environment.setdefault(name, "1")
    return environment


def _copy_log(stream, out, expected=EXPECTED_LOG_LINES):
    """Copy Voila's output line by line to ``out``, leaving out the lines listed in ``expected``.

    Parameters
    ----------
    stream : iterable of str
        Voila's merged standard output and error (its kernels write there too).
    out : text file
        Where the rest goes (our standard error).
    expected : sequence of str
        A line containing any of these is dropped (:data:`EXPECTED_LOG_LINES`).
    """
    for line in stream:
        if not any(text in line for text in expected):
            out.write(line)
            out.flush()


def cmd_demo(args) -> int:

    try:
        import voila  # noqa: F401
    except ImportError:
        raise UsageError("Voila is not installed: pip install 'sketchrig_nb[demo]'") from None
    if args.cull_after < 0 or args.max_kernels < 0:
        raise UsageError("--cull-after and --max-kernels must be 0 (off) or positive")
    from ..demo_app.page import FOLDER_VARIABLE
    from ..demo_app.server import TOKEN_VARIABLE

    port = args.port or _free_port()
    command = voila_command(port, args.no_browser, args.cull_after, args.max_kernels)
    # The page needs this token (once: the browser keeps a cookie); it goes to Voila in its
    # environment, which other users cannot read, never on its command line, which they can.
    token = secrets.token_urlsafe(24)
    url = f"http://127.0.0.1:{port}/?token={token}"
    print(f"sketchrig demo: serving {demo_notebook().name} at {url}  (Ctrl-C to stop)", flush=True)
    environment = {**voila_environment(demo_environment()), TOKEN_VARIABLE: token}
    # The Articulation tab saves its rig here: the kernel runs in the package's folder, not the user's.
    environment.setdefault(FOLDER_VARIABLE, str(Path.cwd() / "sketched_rig"))
    # Voila's output (and its kernels', which inherit it) passes through us, less the expected noise.
    process = subprocess.Popen(command, env=environment, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, errors="replace", bufsize=1)
    copier = threading.Thread(target=_copy_log, args=(process.stdout, sys.stderr), daemon=True)
    copier.start()
    # Stop Voila (and its kernel) on SIGTERM too, or a supervisor's stop orphans it.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        code = process.wait()
        copier.join(5)
        return code
    except KeyboardInterrupt:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt
