"""``ecl view --serve``: which addresses the served viewer listens on, and its arguments."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ecl_sim.viewer import rerun_binary
from tools.cli import build_parser
from tools.view_cmd import cmd_view, main

START_TIMEOUT_S = 30.0
LOOPBACK = {"127.0.0.1", "::1"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc/*/stat's parent ids)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat[stat.rindex(")") + 2:].split()[1])
    found, frontier = [], [pid]
    while frontier:
        kids = [p for p, pp in parents.items() if pp in frontier]
        found += kids
        frontier = kids
    return found


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir() if fd_dir.exists() else ():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return inodes


def _address(hex_addr: str) -> str:
    """/proc/net/tcp{,6}'s address: 32-bit words in host (little-endian) byte order."""
    raw = bytes.fromhex(hex_addr)
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    return socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, words)


def listening(pids) -> set[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state held by ``pids``."""
    out = set()
    for pid in pids:
        inodes = _socket_inodes(pid)
        for table in ("tcp", "tcp6"):
            try:
                lines = Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
            except OSError:
                continue
            for line in lines:
                f = line.split()
                if f[3] == "0A" and f[9] in inodes:  # 0A: TCP_LISTEN
                    addr, port = f[1].split(":")
                    out.add((_address(addr), int(port, 16)))
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    if not sys.platform.startswith("linux"):
        pytest.skip("reads listening sockets from /proc (Linux)")
    if rerun_binary() is None:
        pytest.skip("the rerun viewer binary is not installed")
    import rerun as rr
    path = tmp_path_factory.mktemp("view") / "tiny.rrd"
    rec = rr.RecordingStream("ecl-viewer-test")
    rec.save(str(path))
    rec.log("point", rr.Points3D([[0.0, 0.0, 0.0]]))
    rec.flush()
    rec.disconnect()
    assert path.stat().st_size > 0
    return path


def serve_and_listen(rrd: Path, log: Path, *extra: str) -> tuple[set, int, int]:
    """Start ``ecl view RRD --serve`` on two free ports, wait until both listen, read
    what the server's processes listen on, stop it; returns ({(address, port)}, web
    port, gRPC port)."""
    web, grpc = _free_port(), _free_port()
    cmd = [sys.executable, "-m", "tools.cli", "view", str(rrd), "--serve", "--port", str(web),
           "--grpc-port", str(grpc), *extra]
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            kids = _children(proc.pid)
            found = listening([proc.pid, *kids])
            if {web, grpc} <= {port for _, port in found}:
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the server never listened on {web} and {grpc} "
                            f"(exit {proc.poll()}): {log.read_text()[-2000:]}")
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGTERM)  # ecl view stops the rerun server with it
        try:
            proc.wait(timeout=20)
        finally:
            for pid in kids:  # a server left behind would fail the check below
                if Path(f"/proc/{pid}").exists():
                    os.kill(pid, signal.SIGKILL)
    assert not [pid for pid in kids if Path(f"/proc/{pid}/fd").exists()], "server left running"
    print(f"ecl view --serve {' '.join(extra)}: listening on {sorted(found)}")
    return found, web, grpc


@pytest.mark.parametrize("extra, addresses", [([], {"127.0.0.1"}),
                                              (["--bind", "::1"], {"::1"})])
def test_served_viewer_listens_on_loopback_only_unless_asked(recording, tmp_path, extra,
                                                             addresses):
    found, web, grpc = serve_and_listen(recording, tmp_path / "log.txt", *extra)
    assert {p for _, p in found} == {web, grpc}  # nothing else listens
    assert {a for a, _ in found} == addresses and addresses <= LOOPBACK, found
    log = (tmp_path / "log.txt").read_text()
    assert f"open http://{'[::1]' if extra else '127.0.0.1'}:{web}/" in log
    assert "every network interface" not in log


@pytest.mark.parametrize("wildcard", ["0.0.0.0", "::"])
def test_bind_wildcard_listens_on_all_interfaces_and_warns(recording, tmp_path, wildcard):
    found, web, grpc = serve_and_listen(recording, tmp_path / "log.txt", "--bind", wildcard)
    assert {(wildcard, web), (wildcard, grpc)} <= found, found
    assert "every network interface" in (tmp_path / "log.txt").read_text()


@pytest.mark.parametrize("argv, culprit", [
    (["--bind", "localhost"], "--bind"),
    (["--bind", "300.1.1.1"], "--bind"),
    (["--grpc-port", "0"], "grpc_port"),
    (["--port", "70000"], "web_port"),
])
def test_bad_address_or_port_is_refused_naming_it(tmp_path, capsys, argv, culprit):
    rrd = tmp_path / "missing.rrd"  # never opened: arguments are checked first
    assert main([str(rrd), "--serve", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ecl view: ") and culprit in err


def test_view_flags_and_defaults():
    a = build_parser().parse_args(["view", "ep.rrd"])
    assert a.func is cmd_view and a.target == "ep.rrd"
    assert (a.save, a.serve, a.bind, a.port, a.grpc_port) == (None, False, "127.0.0.1", 9090,
                                                              9876)
    a = build_parser().parse_args(["view", "ep.rrd", "--serve", "--web-port", "8000",
                                   "--grpc-port", "8001", "--bind", "::1"])
    assert (a.serve, a.port, a.grpc_port, a.bind) == (True, 8000, 8001, "::1")


def test_ecl_view_refuses_a_missing_target_in_one_line(tmp_path, capsys):
    from tools.cli import main as ecl
    assert ecl(["view", str(tmp_path / "none.rrd")]) == 2
    missing = tmp_path / "none.rrd"
    assert capsys.readouterr().err == f"ecl: error: {missing}: no such file or folder\n"
    (tmp_path / "notes").mkdir()
    assert ecl(["view", str(tmp_path / "notes")]) == 2
    assert "a folder without traj_data.json" in capsys.readouterr().err


def test_save_writes_the_recording_and_prints_its_path(recording, tmp_path, capsys):
    from tools.cli import main as ecl
    out = tmp_path / "copy" / "saved.rrd"
    assert ecl(["view", str(recording), "--save", str(out)]) == 0
    assert capsys.readouterr().out == f"{out}\n"
    assert out.read_bytes() == recording.read_bytes()
