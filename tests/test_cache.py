"""The build cache checks itself (wmrgen.codegen._build, _cache): a damaged library is found
before ctypes maps it and rebuilt, a compiler that writes nothing usable caches
nothing, CC and CFLAGS key the cache, concurrent builds end with one good folder per
key, and the staging folders of killed builds are cleaned up."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import BuildError, CompilerNotFound, build_library, ensure_build, find_compiler
from wmrgen.errors import DamagedBuild
from wmrgen.codegen import _batch, _build, _cache
from wmrgen.codegen._build import LIBRARY_NAME
from wmrgen.codegen._cache import MANIFEST_NAME, STAGING_MAX_AGE, built_and_loaded, verify_build
from wmrgen.codegen._library import Library, load_library
from wmrgen.model import Structure, library_functions
from wmrgen.sim import read_run
from tiers import exhaustive, slow

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "circle_proposed.toml"
#: The conventional law without compensation: the smallest graph, the quickest build.
SMALL = Structure(law="bc", compensate=False)
#: Concurrent `wmrgen codegen` processes of the concurrency test.
N_PROCESSES = 8
#: A run on a library rebuilt from a damaged cache against one on the intact cache:
#: same C, compiler and flags, so the same machine code; 1e-12 only in case a
#: compiler is not deterministic in instruction order.
REBUILT_ATOL = 1e-12


def _folders(root: Path) -> list[str]:
    return sorted(p.name for p in root.iterdir() if p.name != _build.KNOWN_KEYS)


def _truncate(library: Path, rng) -> str:
    size = library.stat().st_size
    with library.open("r+b") as file:  # in place, as a full disk or a killed copy leaves it
        file.truncate(size // 2)
    return r"libwmrgen\w*\.so has \d+ bytes, its manifest records \d+ \(truncated or replaced\)"


def _garbage(library: Path, rng) -> str:
    size = library.stat().st_size  # the same size: only the digest can tell
    library.write_bytes(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
    return (r"the SHA-256 of libwmrgen\w*\.so is not the one its manifest records "
            r"\(corrupted or replaced\)")


def _delete_library(library: Path, rng) -> str:
    library.unlink()
    return r"there is no libwmrgen\w*\.so"


def _delete_manifest(library: Path, rng) -> str:
    (library.parent / MANIFEST_NAME).unlink()
    return r"there is no manifest\.json"


def _older_manifest(library: Path, rng) -> str:
    manifest = library.parent / MANIFEST_NAME
    document = json.loads(manifest.read_text())
    del document["library"]  # as wmrgen wrote it before the manifest recorded the digest
    manifest.write_text(json.dumps(document))
    return r"its manifest\.json records no SHA-256 of the library \(an older wmrgen built it\)"


def _garbage_manifest(library: Path, rng) -> str:
    (library.parent / MANIFEST_NAME).write_bytes(b"\xff\xfe{not json")
    return r"its manifest\.json is unreadable \(.+\)"


DAMAGES = {"truncated": _truncate, "garbage": _garbage, "no-library": _delete_library,
           "no-manifest": _delete_manifest, "older-manifest": _older_manifest,
           "garbage-manifest": _garbage_manifest}


@pytest.fixture(scope="module")
def small_builds(tmp_path_factory) -> dict:
    """An intact library and batch library of SMALL, each built once for the module
    when a test first asks for it (the fast tier asks for the library only)."""
    root = tmp_path_factory.mktemp("small-builds")
    builders = {"library": ensure_build, "batch": _batch.build_batch}

    class Builds(dict):
        def __missing__(self, kind):
            self[kind] = builders[kind](SMALL, root)
            return self[kind]

    return Builds()


def _seeded(build, root: Path):
    """``build``'s folder copied into ``root`` and found there by the cache (reused): a
    damage test starts from an intact build without compiling one of its own."""
    shutil.copytree(build.directory, root / build.key)
    return build


def _assert_one_good_folder(root: Path, build) -> None:
    assert _folders(root) == [build.key]  # nothing .stale-* or .build-* left
    assert verify_build(build.directory, build.library.name) == build.sha256


# --- a damaged library is found before it is loaded, and rebuilt -----------------------

@pytest.mark.parametrize("damage", exhaustive(DAMAGES, fast={"truncated"}))
def test_damaged_library_is_rebuilt_before_it_is_loaded(tmp_path, rng, damage, small_builds):
    _seeded(small_builds["library"], tmp_path)
    first = ensure_build(SMALL, tmp_path)
    assert first.reused
    problem = damage(first.library, rng)
    with pytest.raises(DamagedBuild, match=problem):
        verify_build(first.directory, LIBRARY_NAME)
    with pytest.warns(RuntimeWarning, match=rf"cached build .*{first.key} is damaged: {problem}"
                                            r"; rebuilding it"):
        library = load_library(SMALL, root=tmp_path)
    assert library.backend == "compiled" and not library.build.reused
    _assert_one_good_folder(tmp_path, library.build)
    symbolic = library.symbolic("plant")
    np.testing.assert_allclose(library.plant([0.1, 0.2, 0.3], [1.0, 0.5], 1.0, 0.0),
                               np.array(symbolic([0.1, 0.2, 0.3], [1.0, 0.5], 1.0, 0.0)).ravel(),
                               rtol=1e-12)


@slow  # the library's damage test above makes the same check in the fast tier
@pytest.mark.parametrize("damage", [_truncate, _garbage], ids=["truncated", "garbage"])
def test_damaged_batch_library_is_rebuilt(tmp_path, rng, damage, small_builds):
    # built, not loaded: this process must never map the file it then damages
    _seeded(small_builds["batch"], tmp_path)
    first = _batch.build_batch(SMALL, tmp_path)
    assert first.reused
    problem = damage(first.library, rng)
    with pytest.warns(RuntimeWarning, match=rf"{first.key} is damaged: {problem}"):
        again = _batch.load_batch(SMALL, root=tmp_path)
    assert again.build.key == first.key and not again.build.reused
    _assert_one_good_folder(tmp_path, again.build)


@slow  # a second rebuild of the library
def test_damage_between_the_build_check_and_the_load_is_caught(tmp_path, rng, small_builds):
    """The load checks the file again, right before ctypes maps it."""
    _seeded(small_builds["library"], tmp_path)
    builds = []

    def make():
        build = ensure_build(SMALL, tmp_path)
        if not builds:
            _truncate(build.library, rng)  # after build_library verified it
        builds.append(build)
        return build

    with pytest.warns(RuntimeWarning, match="truncated or replaced"):
        library = built_and_loaded(make, lambda build: Library(SMALL, "compiled", build))
    assert len(builds) == 2 and not builds[1].reused  # built again after the load refused it
    _assert_one_good_folder(tmp_path, library.build)


def test_the_manifest_records_the_librarys_digest_and_size(tmp_path, small_builds):
    build = _seeded(small_builds["library"], tmp_path)
    record = json.loads((build.directory / MANIFEST_NAME).read_text())["library"]
    assert record == {"file": LIBRARY_NAME, "sha256": build.sha256,
                      "bytes": build.library.stat().st_size}
    assert ensure_build(SMALL, tmp_path).reused  # an intact build is reused without warning


@slow
@pytest.mark.parametrize("damage", [_truncate, _garbage], ids=["truncated", "garbage"])
def test_wmrgen_sim_rebuilds_a_damaged_cache(tmp_path, rng, damage, library):
    scenario = wmrgen.load_scenario(SCENARIO)
    root, out = tmp_path / "cache", tmp_path / "out"
    build = ensure_build(scenario.structure, root)  # built, never loaded in this process
    damage(build.library, rng)
    completed = subprocess.run([sys.executable, "-m", "wmrgen", "sim", "--build-root", str(root),
                                "--out", str(out), str(SCENARIO)],
                               capture_output=True, text=True, check=False, timeout=300)
    assert completed.returncode != -signal.SIGBUS, "the damaged library was mapped"
    assert completed.returncode == 0, completed.stderr
    warnings = [line for line in completed.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith("wmrgen: warning: cached build "), \
        completed.stderr
    assert f"{build.key} is damaged: " in warnings[0] and warnings[0].endswith("; rebuilding it")
    assert _folders(root) == [build.key]
    verify_build(build.directory, LIBRARY_NAME)
    written = read_run(out / scenario.name).signals
    expected = wmrgen.simulate(scenario, library)  # the intact cache of the session
    for column, name in enumerate(expected.names):
        np.testing.assert_allclose(written[name], expected.signals[:, column], rtol=0,
                                   atol=REBUILT_ATOL, err_msg=name)


# --- a compiler that writes nothing usable caches nothing ----------------------------

def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


#: Bodies of fake compilers that exit 0: nothing, an empty library, a library of text.
FAKE_COMPILERS = {
    "no-output": ("exit 0\n", r"the compiler exited 0 but wrote no libwmrgen_generated\.so"),
    "empty-output": ('while [ $# -gt 0 ]; do [ "$1" = -o ] && : > "$2"; shift; done\n',
                     r"the compiler wrote an empty libwmrgen_generated\.so"),
    "not-a-library": ('while [ $# -gt 0 ]; do [ "$1" = -o ] && echo garbage > "$2"; shift; done\n',
                      r"the new libwmrgen_generated\.so does not load: OSError: .*"),
}


@pytest.mark.parametrize("via", ["--compiler", "CC"])
@pytest.mark.parametrize("fake", FAKE_COMPILERS, ids=FAKE_COMPILERS.keys())
def test_a_compiler_that_writes_nothing_usable_caches_nothing(tmp_path, monkeypatch, via, fake):
    body, message = FAKE_COMPILERS[fake]
    compiler = _script(tmp_path / "fakecc", body)
    root = tmp_path / "cache"
    if via == "CC":
        monkeypatch.setenv("CC", str(compiler))
    with pytest.raises(BuildError, match=message):
        build_library(library_functions(SMALL)[:1], root=root,
                      compiler=str(compiler) if via == "--compiler" else None)
    assert _folders(root) == []


def test_wmrgen_codegen_reports_a_compiler_that_writes_nothing(tmp_path):
    compiler = _script(tmp_path / "fakecc", "exit 0\n")
    completed = subprocess.run([sys.executable, "-m", "wmrgen", "codegen", "--build-root",
                                str(tmp_path / "cache"), "--compiler", str(compiler),
                                str(SCENARIO)], capture_output=True, text=True, check=False,
                               timeout=300)
    assert completed.returncode == 1
    assert "wmrgen: error: the compiler exited 0 but wrote no" in completed.stderr
    assert _folders(tmp_path / "cache") == []


# --- CC and CFLAGS --------------------------------------------------------------------

@pytest.fixture
def plain_environment(monkeypatch):
    """No CC or CFLAGS of the test runner's own."""
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("CFLAGS", raising=False)
    return monkeypatch


def test_cflags_are_appended_to_the_flags_and_change_the_key(tmp_path, plain_environment):
    functions = library_functions(SMALL)[:1]
    base = build_library(functions, root=tmp_path)
    plain_environment.setenv("CFLAGS", "-DWMRGEN_CFLAGS_TEST=1 -g0")
    other = build_library(functions, root=tmp_path)
    assert other.key != base.key and not other.reused
    flags = json.loads((other.directory / MANIFEST_NAME).read_text())["flags"]
    assert flags == [*_build.DEFAULT_FLAGS, "-DWMRGEN_CFLAGS_TEST=1", "-g0"]
    plain_environment.delenv("CFLAGS")
    assert build_library(functions, root=tmp_path).key == base.key  # back to the first


def test_cflags_reach_the_compiler(tmp_path, plain_environment):
    plain_environment.setenv("CFLAGS", "-fno-such-option-wmrgen")
    with pytest.raises(BuildError, match="unrecognized command-line option|unknown argument"):
        build_library(library_functions(SMALL)[:1], root=tmp_path)
    assert _folders(tmp_path) == []


def test_cc_names_the_compiler_and_changes_the_key(tmp_path, plain_environment):
    functions = library_functions(SMALL)[:1]
    base = build_library(functions, root=tmp_path / "cache")
    wrapper = _script(tmp_path / "mycc", f'exec {find_compiler()} "$@"\n')
    plain_environment.setenv("CC", str(wrapper))
    assert find_compiler() == str(wrapper)
    assert find_compiler("cc") != str(wrapper)  # --compiler wins over CC
    other = build_library(functions, root=tmp_path / "cache")
    assert other.key != base.key and not other.reused
    assert json.loads((other.directory / MANIFEST_NAME).read_text())["compiler"] == str(wrapper)


@pytest.mark.parametrize("variable, value, error, message", [
    ("CC", "no-such-compiler-wmrgen", CompilerNotFound,
     r"no C compiler found \(looked for CC=no-such-compiler-wmrgen\)"),
    ("CC", "ccache no-such-compiler-wmrgen", BuildError,
     r"CC='ccache no-such-compiler-wmrgen' is not one program: .*put its flags in CFLAGS"),
    ("CFLAGS", "-DX='unbalanced", BuildError, r"CFLAGS=.* cannot be split into flags"),
], ids=["CC-missing", "CC-with-words", "CFLAGS-unbalanced"])
def test_unusable_cc_or_cflags_is_a_clear_error(tmp_path, plain_environment, variable, value,
                                                 error, message):
    plain_environment.setenv(variable, value)
    with pytest.raises(error, match=message):
        build_library(library_functions(SMALL)[:1], root=tmp_path)
    assert not tmp_path.exists() or _folders(tmp_path) == []


# --- concurrency and leftovers -------------------------------------------------------

@slow
def test_concurrent_codegen_processes_build_one_good_library(tmp_path):
    root = tmp_path / "cache"
    command = [sys.executable, "-m", "wmrgen", "codegen", "--build-root", str(root), str(SCENARIO)]
    processes = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True) for _ in range(N_PROCESSES)]
    results = [(p.returncode, *p.communicate(timeout=600)) for p in processes]
    results = [(p.returncode, out, err) for p, (_, out, err) in zip(processes, results)]
    assert [code for code, _, _ in results] == [0] * N_PROCESSES, [err for _, _, err in results]
    assert not any("warning" in err for _, _, err in results)
    (key,) = _folders(root)  # one folder, and no .build-* or .stale-* left
    manifest = json.loads((root / key / MANIFEST_NAME).read_text())
    assert manifest["key"] == key
    assert verify_build(root / key, LIBRARY_NAME) == manifest["library"]["sha256"]
    assert all(key in out for _, out, _ in results)  # every process names the same build


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


@slow  # a build of its own, after the leftovers are laid out
def test_staging_folders_of_killed_builds_are_removed_by_the_next_build(tmp_path):
    host = _cache._HOST
    old = time.time() - STAGING_MAX_AGE - 60
    leftovers = {  # name: (age in seconds or None for now, removed?)
        f".build-{_dead_pid()}-{host}-abc123de": (None, True),  # its process is gone
        f".build-{os.getpid()}-{host}-old12345": (old, True),  # alive pid, but over an hour
        ".build-legacyx1": (old, True),  # an older wmrgen's name, over an hour
        ".stale-0123456789abcdef-1-0a0b0c0d": (None, True),  # an interrupted repair
        f".build-{os.getpid()}-{host}-live1234": (None, False),  # a build running now
        f".build-{_dead_pid()}-otherhost-abcd1234": (None, False),  # can't tell: too young
        ".build-legacyx2": (None, False),
    }
    for name, (mtime, _) in leftovers.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "wmrgen_generated.c").write_text("/* half written */\n")
        if mtime is not None:
            os.utime(tmp_path / name, (mtime, mtime))
    build = ensure_build(SMALL, tmp_path)
    kept = sorted(name for name, (_, removed) in leftovers.items() if not removed)
    assert _folders(tmp_path) == sorted([build.key, *kept])


def test_a_reuse_does_not_touch_the_root(tmp_path, small_builds):
    """Reusing an intact build only reads: a read-only cache still serves it."""
    build = _seeded(small_builds["library"], tmp_path)
    (tmp_path / ".build-legacyx3").mkdir()
    os.utime(tmp_path / ".build-legacyx3", (0, 0))
    assert ensure_build(SMALL, tmp_path).reused
    assert _folders(tmp_path) == [".build-legacyx3", build.key]
