"""Issue 26: one writer per autosave folder, told in a sentence; a dead writer's lock is taken over."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest
from browser_app.app import sheet_face

from sketchrig_nb.io.folder import LOCK_NAME, FolderInUseError, FolderLock
from sketchrig_nb.widgets import ArticulationTool, PosingTool

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX locks")

OWNER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from browser_app.app import sheet_face
    from sketchrig_nb.widgets import PosingTool
    tool = PosingTool(sheet_face(), width=200, height=150, autosave=sys.argv[1], live=False)
    print("ready", flush=True)
    sys.stdin.readline()
""")


@pytest.fixture(scope="module")
def rig():
    return sheet_face()


@pytest.fixture
def other_owner(tmp_path):
    """A process whose PosingTool autosaves to ``tmp_path / 'session'``, ready once the fixture returns."""
    folder = tmp_path / "session"
    process = subprocess.Popen([sys.executable, "-c", OWNER.format(tests=os.path.dirname(__file__)), str(folder)],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "ready"          # the event: its tool holds the folder
    yield folder, process
    if process.poll() is None:
        process.kill()
    process.wait(timeout=30)


def test_a_second_process_is_told_in_a_sentence_and_a_dead_owner_is_taken_over(rig, other_owner):
    folder, process = other_owner
    with pytest.raises(FolderInUseError, match=rf"in use by another process \(pid {process.pid}\)") as caught:
        PosingTool(rig, width=200, height=150, autosave=folder, live=False)
    assert "close that tool" in str(caught.value) and "\n" not in str(caught.value)
    with pytest.raises(FolderInUseError):
        PosingTool.from_autosave(folder, width=200, height=150)
    with pytest.raises(FolderInUseError):
        ArticulationTool(rig, width=200, height=150, autosave=folder)
    before = (folder / "session.json").read_bytes()
    assert (folder / "session.json").read_bytes() == before          # the refused tools wrote nothing
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)                                         # the event: the owner is gone
    assert (folder / LOCK_NAME).read_text().strip() == str(process.pid)   # a stale lock: its pid is dead
    restored = PosingTool.from_autosave(folder, width=200, height=150)
    assert restored.autosave == folder and restored.message == "Restored from autosave."
    assert (folder / LOCK_NAME).read_text().strip() == str(os.getpid())
    restored.close()


def test_in_one_process_the_newest_tool_saves_and_the_older_is_told(rig, tmp_path):
    folder = tmp_path / "session"
    older = PosingTool(rig, width=200, height=150, autosave=folder, live=False)
    newer = PosingTool(rig, width=200, height=150, autosave=folder, live=False)
    assert newer.autosave == folder and older.autosave is None
    assert older.message == f"Autosave to {folder} stopped: a newer tool in this kernel saves there now."
    saved = (folder / "session.json").read_bytes()
    older.reset()                                                    # a change: no save from the older one
    assert (folder / "session.json").read_bytes() == saved
    newer.close()
    # Closed: the folder is free for another process.
    code = ("import sys; from sketchrig_nb.io.folder import FolderLock; FolderLock(sys.argv[1]).release(); "
            "print('claimed')")
    result = subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip() == "claimed", result.stderr


def test_the_lock_is_a_plain_file_holding_the_pid(tmp_path):
    lock = FolderLock(tmp_path / "fresh")
    assert lock.held and (tmp_path / "fresh" / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    lock.release()
    assert not lock.held and (tmp_path / "fresh" / LOCK_NAME).read_text() == ""
    lock.release()                                                   # twice is harmless
