"""pytest glue for tests that need a SocketCAN ``vcan0``: mark them ``@pytest.mark.vcan``.

* vcan0 on this host (or can be created), or we are the guest (HYDRODRIVE_IN_VM=1):
  vcan tests run here, normally.
* otherwise, if a QEMU VM is possible (see vcan_vm.py): every selected vcan test is swapped
  for a stand-in with the same node id; before the first test runs, one guest pytest runs all
  of them at once inside the VM (``--junitxml`` on the shared file system), and each stand-in
  then reports the guest's outcome for its id: passed, failed (with the guest's failure text),
  skipped or xfailed.  Set HYDRODRIVE_FORCE_VM=1 to take this path even if the host has vcan0.
* neither: vcan tests are skipped with the reason, or fail if HYDRODRIVE_REQUIRE_VCAN=1 (CI).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pytest

# Import the stdlib-only harness from this directory whatever pytest's import mode is.
sys.path.insert(0, str(Path(__file__).resolve().parent))
import vcan_vm

MARKER = "vcan"


@dataclass(frozen=True)
class GuestOutcome:
    outcome: str  # passed | failed | skipped | xfailed
    message: str = ""


@dataclass
class Forwarding:
    """Session state of the VM path: the stand-ins and what the guest said about them."""

    items: list[GuestItem]
    results: dict[tuple[str, str], GuestOutcome] = field(default_factory=dict)
    fallback: GuestOutcome | None = None  # for ids the guest reported nothing about


FORWARDING = pytest.StashKey[Forwarding]()


class GuestFailure(Exception):
    """A vcan test that failed inside the VM; its text is the guest's report."""


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", f"{MARKER}: needs a SocketCAN vcan0 (runs in a QEMU VM if the host has none)")


def _env_flag(name: str) -> bool:
    return os.environ.get(name) == "1"


@pytest.hookimpl(trylast=True)  # after -k/-m deselection: only the selected tests go to the VM
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    wanted = [item for item in items if item.get_closest_marker(MARKER)]
    if not wanted:
        return
    on_host = not vcan_vm.in_vm() and not _env_flag("HYDRODRIVE_FORCE_VM") and vcan_vm.host_vcan_available()
    if on_host:
        return
    if vcan_vm.in_vm():
        return
    stand_ins = {id(item): GuestItem.from_parent(item.parent, name=item.name, original=item)
                 for item in wanted}
    items[:] = [stand_ins.get(id(item), item) for item in items]
    config.stash[FORWARDING] = Forwarding(list(stand_ins.values()))


@pytest.hookimpl(wrapper=True)
def pytest_runtestloop(session: pytest.Session) -> object:
    forwarding = session.config.stash.get(FORWARDING, None)
    collect_failed = session.testsfailed and not session.config.option.continue_on_collection_errors
    if forwarding and not session.config.option.collectonly and not collect_failed:
        capman = session.config.pluginmanager.getplugin("capturemanager")
        with capman.global_and_fixture_disabled():  # show downloads and guest output live
            forwarding.results, forwarding.fallback = _run_in_guest(session.config,
                                                                    forwarding.items)
    return (yield)


class GuestItem(pytest.Item):
    """Host stand-in for a vcan test: same node id, reports the outcome the guest had."""

    def __init__(self, *, original: pytest.Item, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.original = original
        self.keywords.update(original.keywords)

    def iter_markers_with_node(
            self, name: str | None = None) -> Iterator[tuple[pytest.Item | pytest.Collector, pytest.Mark]]:
        # Only the vcan mark: the guest has already applied skipif/xfail/... marks, and the host
        # must not apply them a second time to the guest's verdict.
        for node, mark in self.original.iter_markers_with_node(name):
            if mark.name == MARKER:
                yield node, mark

    def reportinfo(self) -> tuple[os.PathLike[str] | str, int | None, str]:
        return self.original.reportinfo()

    def runtest(self) -> None:
        forwarding = self.config.stash[FORWARDING]
        result = forwarding.results.get(junit_key(self.nodeid), forwarding.fallback)
        if result is None:
            pytest.fail("the vcan VM run did not happen (was the test loop interrupted?)")
        if result.outcome == "skipped":  # reported at the test's line, like a skip marker
            raise pytest.skip.Exception(result.message, _use_item_location=True)
        if result.outcome == "xfailed":
            pytest.xfail(result.message)
        if result.outcome == "failed":
            raise GuestFailure(result.message)

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException],
                     style: str | None = None) -> str:
        if isinstance(excinfo.value, GuestFailure):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo))


def junit_key(nodeid: str) -> tuple[str, str]:
    """(classname, name) under which pytest's junitxml records `nodeid` (as its
    mangle_test_address does): the guest's report is keyed by exactly that."""
    path, bracket, params = nodeid.partition("[")
    names = path.split("::")
    names[0] = re.sub(r"\.py$", "", names[0].replace("/", "."))
    names[-1] += bracket + params
    return ".".join(names[:-1]), names[-1]


def _guest_argv(config: pytest.Config, junit: Path, nodeids: Sequence[str]) -> list[str]:
    """One pytest for all the ids; same rootdir and ini file, so the guest's ids are ours."""
    argv = [sys.executable, "-m", "pytest", "-v", "-p", "no:cacheprovider",
            "--rootdir", str(config.rootpath), "--junitxml", str(junit)]
    if config.inipath:
        argv += ["-c", str(config.inipath)]
    for nodeid in nodeids:  # absolute paths: the guest may start in another directory
        path, sep, rest = nodeid.partition("::")
        argv.append(str(config.rootpath / path) + sep + rest)
    return argv


def _run_in_guest(config: pytest.Config, items: Sequence[GuestItem]
                  ) -> tuple[dict[tuple[str, str], GuestOutcome], GuestOutcome]:
    ok, why = vcan_vm.vm_possible()
    if not ok:
        reason = f"no SocketCAN vcan0 on this host and no QEMU VM possible: {why}"
        if _env_flag("HYDRODRIVE_REQUIRE_VCAN"):
            return {}, GuestOutcome("failed", f"HYDRODRIVE_REQUIRE_VCAN=1, but {reason}")
        return {}, GuestOutcome("skipped", reason)
    vcan_vm.progress(f"running {len(items)} vcan test(s) in the QEMU VM ...")
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="vcan-guest-") as tmp:
        junit = Path(tmp) / "junit.xml"
        rc, output = vcan_vm.run_in_vm(
            _guest_argv(config, junit, [item.nodeid for item in items]),
            cwd=config.invocation_params.dir,
            on_output=lambda line: print(f"guest| {line}", file=sys.stderr, flush=True))
        results = parse_junit(junit) if junit.exists() else {}
    vcan_vm.progress(f"guest pytest ended with status {rc} after {time.monotonic() - t0:.1f} s")
    status = {vcan_vm.TIMEOUT_RC: "timed out, see HYDRODRIVE_VM_TIMEOUT",
              vcan_vm.VM_FAILED_RC: "the VM failed"}.get(rc, f"status {rc}")
    tail = "\n".join(output.splitlines()[-40:])
    return results, GuestOutcome(
        "failed", f"the guest pytest run ({status}) reported nothing for this test; "
                  f"the end of its output:\n{tail}")


def parse_junit(path: Path) -> dict[tuple[str, str], GuestOutcome]:
    """Outcome per (classname, name) from a pytest --junitxml report."""
    results: dict[tuple[str, str], GuestOutcome] = {}
    for case in ET.parse(path).iter("testcase"):
        key = (case.get("classname", ""), case.get("name", ""))
        failures = [c for c in case if c.tag in ("failure", "error")]
        skipped = case.find("skipped")
        if failures:
            text = "\n\n".join(f"{c.get('message', '')}\n\n{c.text or ''}" for c in failures)
            results[key] = GuestOutcome("failed", f"failed inside the vcan VM:\n{text}")
        elif skipped is not None:
            kind = "xfailed" if skipped.get("type") == "pytest.xfail" else "skipped"
            results[key] = GuestOutcome(kind, f"[in VM] {skipped.get('message', '')}")
        else:
            results[key] = GuestOutcome("passed")
    return results
