"""What the corpus cannot hold (device nodes, FIFOs, symlink loops, live peers): outputs never replace a
non-regular file, a peer that is not a Dask scheduler is refused in seconds, the export picks its format from
the file name, and predictions that would grow without bound are flagged."""

from __future__ import annotations

import json
import os
import socket
import stat
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from cli_helpers import run_in_process

from apt_design.cli import export as cli_export
from apt_design.cli import sim as cli_sim
from apt_design.cli import synth as cli_synth
from apt_design.errors import ConfigError
from apt_design.io.atomic import write_text_atomic
from apt_design.recipe.executors import probe_scheduler
from apt_design.report.html import markdown_to_html, md_escape

ROOT = Path(__file__).resolve().parents[1]
PI = ["--method", "given", "--kp", "0.0052", "--ki", "23"]


def _special_files(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    yield fifo
    if os.geteuid() == 0:  # a copy of /dev/null, in a folder of the test's own
        dev = tmp_path / "null"
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        yield dev


def test_no_artefact_replaces_a_device_or_a_fifo(tmp_path, capsys):
    for target in _special_files(tmp_path):
        kind = os.stat(target).st_mode
        with pytest.raises(ConfigError, match="not a regular file"):
            write_text_atomic(target, "x")
        code, _, err = run_in_process(cli_synth.main, ["apt-synth", "pi", "paper-fsm", *PI, "-o", str(target)], capsys)
        assert code == 2 and "not a regular file" in err, err
        assert os.stat(target).st_mode == kind  # still the node it was
        link = tmp_path / f"link-to-{target.name}.json"
        link.symlink_to(target)
        code, _, err = run_in_process(cli_synth.main, ["apt-synth", "pi", "paper-fsm", *PI, "-o", str(link)], capsys)
        assert code == 2 and "not a regular file" in err, err
        assert link.is_symlink() and os.stat(target).st_mode == kind


def test_a_symlink_loop_as_a_log_or_an_artefact_is_one_line(tmp_path, capsys):
    (tmp_path / "a.npz").symlink_to(tmp_path / "b.npz")
    (tmp_path / "b.npz").symlink_to(tmp_path / "a.npz")
    for main, argv in ((cli_sim.main, ["apt-sim", "predict", "paper-fsm", str(tmp_path / "a.npz"), "-o",
                                       str(tmp_path / "p.npz")]),
                       (cli_export.main, ["apt-export", str(tmp_path / "a.npz"), "--fs", "1e4", "-o",
                                          str(tmp_path / "k.h")])):
        code, _, err = run_in_process(main, argv, capsys)
        assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert "a.npz" in err


@pytest.fixture()
def http_server():
    srv = ThreadingHTTPServer(("127.0.0.1", 0), SimpleHTTPRequestHandler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield srv.server_port
    srv.shutdown()


def test_a_peer_that_is_not_a_dask_scheduler_is_refused_in_seconds(http_server):
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)  # accepts, never answers
    try:
        for port in (http_server, silent.getsockname()[1]):
            t0 = time.monotonic()
            with pytest.raises(ConfigError, match="not a Dask scheduler"):
                probe_scheduler(f"tcp://127.0.0.1:{port}", timeout=1.0)
            assert time.monotonic() - t0 < 5
    finally:
        silent.close()
    with pytest.raises(ConfigError, match="cannot reach"):
        probe_scheduler("tcp://127.0.0.1:1", timeout=1.0)


def test_the_export_format_and_name_come_from_the_file_name(tmp_path, capsys):
    src = tmp_path / "k.json"
    src.write_text(json.dumps({"schema": "apt-design/controller/1", "kind": "pi", "kp": 0.0052, "ki": 23.0}))
    code, _, err = run_in_process(cli_export.main, ["apt-export", str(src), "--fs", "1e4", "-o",
                                                    str(tmp_path / "fsm-pi.json")], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "fsm-pi.json").read_text())
    assert doc["schema"] == "apt-design/discrete-controller/1" and doc["name"] == "fsm_pi"
    code, _, err = run_in_process(cli_export.main, ["apt-export", str(src), "--fs", "1e4", "-o",
                                                    str(tmp_path / "Loop 2.h")], capsys)
    assert code == 0, err
    assert "loop_2_step(" in (tmp_path / "Loop 2.h").read_text()


def test_an_unbounded_model_is_predicted_with_a_warning(tmp_path, capsys):
    base = json.loads((ROOT / "tests" / "corpus" / "base" / "fsm.json").read_text())
    for what, edit in (("unstable", lambda d: d["linear"].update(A=[[100.0]], B=[[1.0]], C=[[1.0]], D=[[0.0]])),
                       ("Bouc-Wen of input 1 is unbounded", lambda d: d["hysteresis"][0].update(beta=-0.05))):
        d = json.loads(json.dumps(base))
        edit(d)
        (tmp_path / "m.json").write_text(json.dumps(d))
        code, _, err = run_in_process(cli_sim.main, ["apt-sim", "predict", str(tmp_path / "m.json"),
                                                     str(ROOT / "data" / "fsm_chirp_small.npz"), "-o",
                                                     str(tmp_path / "p.npz")], capsys)
        assert what in err and "warning:" in err, err


def test_a_label_cannot_start_a_heading_or_a_table_cell():
    label = md_escape("pi\n# heading | cell `code` **bold**")
    assert "\n" not in label
    html = markdown_to_html([f"| figure | {label} |", "|---|---|", "| x | 1 |", f"- **{label}**: pi"], "t")
    assert "<h1" not in html.split("</header>")[-1] and "<th>pi # heading | cell `code` **bold**</th>" in html


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has a SIGTERM handler yet (the kernel's caught-signal mask): before that, during the
    interpreter's own start-up, no Python code can answer a signal."""
    import signal

    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(next(ln.split()[1] for ln in text.splitlines() if ln.startswith("SigCgt:")), 16)
    return bool(mask & (1 << (signal.SIGTERM - 1)))


@pytest.mark.parametrize("delay", [0.0, 0.2, 0.5, 1.0, 1.5, 2.2])
def test_sigterm_at_any_moment_exits_130_and_leaves_no_temporary(tmp_path, delay):
    import signal
    import subprocess
    import sys

    exe = Path(sys.executable).parent / "apt-synth"
    proc = subprocess.Popen([str(exe), "pi", "paper-fsm", *PI, "-o", str(tmp_path / "k.json")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not _catches_sigterm(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    proc.send_signal(signal.SIGTERM)  # a second one, during the first one's clean-up
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 130), (proc.returncode, err)  # 0: it had finished
    assert "Traceback" not in err
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left in ([], ["k.json"], ["k.json", "k.png"]), left  # whole artefacts or none, no temporary
