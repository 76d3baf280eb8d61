"""Exports under faults (the hostile-inputs issue, class 1): an export folder or FMU is
staged under a name of its own beside its target and swapped in whole, so a full disk,
two exports at once or a kill leave the earlier output as it was; every I/O error names
the file; SIGTERM removes the staging files and temporary folders and kills the compiler.

Faults are injected two ways: in this process, an OSError without a file name where the
disk fills (what a full disk gives a write), and in a real process, a file-size limit
(RLIMIT_FSIZE: the kernel refuses the write with EFBIG) and real signals."""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest

from tiers import slow
from wmrgen.cli import main
from wmrgen.cli._main import TERMINATED

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PAPER = SCENARIOS / "circle_proposed.toml"
OTHER = SCENARIOS / "straight_conventional.toml"
#: The file-size limit of the faulty export [bytes]: the Makefile and the example fit
#: (under 4 kB), CasADi's generated C (about 40 kB for the paper's law) does not.
FILE_SIZE_LIMIT = 16 * 1024
#: How long a started export may take to reach its compiler [s].
COMPILER_WAIT = 60.0


def _contents(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _hidden(folder: Path) -> list[str]:
    """Staging files and folders left beside an output."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def _no_space(monkeypatch, name: str) -> None:
    """Writing a file called ``name`` fails as a full disk fails it: ENOSPC, no file name."""
    write_text = Path.write_text

    def full(self, *args, **kwargs):
        if self.name == name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return write_text(self, *args, **kwargs)
    monkeypatch.setattr(Path, "write_text", full)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- export-c ------------------------------------------------------------------------

@pytest.fixture
def exported(tmp_path, capsys) -> Path:
    """An export-c folder of the paper's circle, with a file and a folder of the user's."""
    folder = tmp_path / "M" / "ctl"
    assert main(["export-c", str(PAPER), "--out", str(folder)]) == 0
    (folder / "notes.txt").write_text("mine")
    (folder / "build").mkdir()
    (folder / "build" / "log").write_text("also mine")
    capsys.readouterr()
    return folder


@pytest.mark.parametrize("failing", ["wmr.c", pytest.param("README.md", marks=slow),
                                     pytest.param("Makefile", marks=slow)])
def test_a_full_disk_leaves_the_earlier_export_whole_and_names_the_file(exported, capsys,
                                                                        monkeypatch, failing):
    before = _contents(exported)
    _no_space(monkeypatch, failing)
    assert main(["export-c", str(OTHER), "--out", str(exported)]) == 1
    line = _one_error_line(capsys)
    assert line == (f"wmrgen: error: cannot write {exported / failing}: "
                    f"{os.strerror(errno.ENOSPC)}")
    assert _contents(exported) == before  # not a mixture of two exports
    assert _hidden(exported.parent) == []


def test_an_export_replaces_the_folder_whole_and_keeps_the_users_files(exported, capsys):
    first = _contents(exported)
    inode = exported.stat().st_ino
    (exported / "link").symlink_to("notes.txt")
    assert main(["export-c", str(OTHER), "--out", str(exported)]) == 0
    after = _contents(exported)
    assert after["notes.txt"] == b"mine" and after["build/log"] == b"also mine"
    assert os.readlink(exported / "link") == "notes.txt"
    assert after["wmr.c"] != first["wmr.c"]  # the other scenario's controller
    assert exported.stat().st_ino != inode  # a new folder in the old one's place
    assert _hidden(exported.parent) == []


def test_a_failed_measurement_leaves_the_earlier_export(exported, capsys, monkeypatch):
    from wmrgen.codegen import _export
    from wmrgen.errors import ExportError

    def broken(*args, **kwargs):
        raise ExportError("measuring wmr.c with cc failed")
    monkeypatch.setattr(_export, "measure", broken)
    before = _contents(exported)
    assert main(["export-c", str(OTHER), "--out", str(exported)]) == 1
    assert "measuring wmr.c" in _one_error_line(capsys)
    assert _contents(exported) == before and _hidden(exported.parent) == []


# -- export-fmu ----------------------------------------------------------------------

@slow  # two FMU builds
def test_a_full_disk_leaves_the_earlier_fmu_and_names_it(tmp_path, capsys, monkeypatch):
    fmu = tmp_path / "c.fmu"
    assert main(["export-fmu", str(PAPER), "--out", str(fmu)]) == 0
    before = fmu.read_bytes()
    capsys.readouterr()
    writestr = zipfile.ZipFile.writestr

    def full(self, entry, data, *args, **kwargs):
        if str(getattr(entry, "filename", entry)).startswith("binaries"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return writestr(self, entry, data, *args, **kwargs)
    monkeypatch.setattr(zipfile.ZipFile, "writestr", full)
    assert main(["export-fmu", str(OTHER), "--out", str(fmu)]) == 1
    assert _one_error_line(capsys) == (f"wmrgen: error: cannot write {fmu}: "
                                       f"{os.strerror(errno.ENOSPC)}")
    assert fmu.read_bytes() == before and _hidden(tmp_path) == []


# -- real processes: a file-size limit, two exports at once, SIGTERM ------------------

def _wmrgen(*args, cwd: Path, env: dict | None = None, limit: int | None = None):
    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return subprocess.Popen([sys.executable, "-m", "wmrgen", *map(str, args)], cwd=cwd,
                            env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=limited if limit else None)


@slow  # two processes, each a cold export
def test_a_write_the_kernel_refuses_leaves_the_earlier_export(tmp_path):
    folder = tmp_path / "ctl"
    assert _wmrgen("export-c", PAPER, "--out", folder, cwd=tmp_path).wait(timeout=300) == 0
    before = _contents(folder)
    process = _wmrgen("export-c", OTHER, "--out", folder, cwd=tmp_path, limit=FILE_SIZE_LIMIT)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 1, err
    # CasADi's write of its C is the first the kernel refuses: CasADi says nothing and
    # leaves the file cut short, which the export finds
    assert err.startswith(f"wmrgen: error: cannot write {folder / 'wmr_generated.c'}: CasADi "
                          "wrote it cut short") and len(err.splitlines()) == 1, err
    assert _contents(folder) == before and _hidden(tmp_path) == []


@slow  # two FMU builds
def test_two_exports_into_one_fmu_give_a_whole_archive(tmp_path, monkeypatch):
    """The first export pauses while it writes the archive; the second writes the same
    file meanwhile. Each stages under a name of its own, so the last to finish leaves
    its whole archive (with one staging name for all, they wrote into one file)."""
    from wmrgen.codegen._fmu import export_fmu
    from wmrgen.scenario import load_scenario

    fmu, writing, second_done = tmp_path / "x.fmu", threading.Event(), threading.Event()
    writestr, failures = zipfile.ZipFile.writestr, []

    def paused(self, *args, **kwargs):
        if threading.current_thread().name == "first" and not writing.is_set():
            writing.set()
            second_done.wait(timeout=COMPILER_WAIT)
        return writestr(self, *args, **kwargs)
    monkeypatch.setattr(zipfile.ZipFile, "writestr", paused)

    def first():
        try:
            export_fmu(load_scenario(PAPER), fmu)
        except Exception as exc:  # noqa: BLE001 - reported below
            failures.append(exc)
    thread = threading.Thread(target=first, name="first")
    thread.start()
    while not writing.wait(timeout=0.1):
        assert thread.is_alive(), failures
    export_fmu(load_scenario(OTHER), fmu)
    second_done.set()
    thread.join()
    assert failures == []
    with zipfile.ZipFile(fmu) as archive:
        assert archive.testzip() is None  # every member's CRC
        assert 'description="circle_proposed:' in archive.read("modelDescription.xml").decode()
    assert _hidden(tmp_path) == []


def _descendants(pid: int) -> set[int]:
    """The processes below ``pid`` (from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _compiling(pid: int) -> set[int]:
    """The compiler processes below ``pid``."""
    names = {}
    for child in _descendants(pid):
        try:
            names[child] = Path(f"/proc/{child}/comm").read_text().strip()
        except OSError:
            pass
    return {child for child, name in names.items() if name in ("cc", "gcc", "clang", "cc1")}


def _running(pid: int) -> bool:
    """``pid`` is a process that has not ended (a zombie has: it waits to be reaped)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@slow  # a process started, then stopped while it compiles
@pytest.mark.parametrize("command, out", [("export-fmu", "c.fmu"), ("export-c", "ctl")])
def test_sigterm_while_compiling_cleans_up_and_kills_the_compiler(tmp_path, command, out):
    temp = tmp_path / "tmp"
    temp.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    build_root = tmp_path / "builds"  # cold: the export compiles its controller
    process = _wmrgen(command, PAPER, "--out", out, cwd=work,
                      env={"TMPDIR": str(temp), "WMRGEN_BUILD_ROOT": str(build_root)})
    deadline = time.monotonic() + COMPILER_WAIT
    compilers: set[int] = set()
    while not compilers and time.monotonic() < deadline and process.poll() is None:
        compilers = _compiling(process.pid)
        time.sleep(0.02)
    assert compilers, "the export never started a compiler"
    process.send_signal(signal.SIGTERM)
    stdout, err = process.communicate(timeout=60)
    assert process.returncode == TERMINATED, err
    assert err.strip().splitlines() == [f"wmrgen {command}: terminated; earlier outputs are "
                                        "as they were"]
    assert not any(_running(pid) for pid in compilers)
    assert list(temp.iterdir()) == []  # no wmrgen-fmu-*, wmrgen-export-* or tmp* folders
    assert list(work.iterdir()) == []  # neither the output nor its staging
