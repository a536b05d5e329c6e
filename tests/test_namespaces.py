"""Two bridges' graphs in one ROS domain at once, each under its own namespace (bridge-run
--namespace), without cross-talk.

- "north": tests/fixtures/digest_lockstep.yaml (the graph's fingerprint run: plant, supervisor,
  four tendons with dither, monitor in one process; seed 1), under /north;
- "south": tests/fixtures/across_hosts.yaml (Bridge 2 at 40 m/s, seed 5, no dither) with one
  process per node, under /south.

Both run concurrently in the same domain, each with its own recorder. A message of one bridge
reaching the other (a doubled sample, a foreign command, a second /clock) would change that
bridge's bag, so each is compared with its own reference bit for bit: north's with the digests of
tests/fixtures/graph_digests.json (recorded at the root namespace), south's with the in-process
simulator's run of its scenario. Every topic of each bag lies beneath its namespace, /clock and
/diagnostics included, and the report reads a namespaced bag.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from bridge_graph import contract
from bridge_graph.contract import CABLES, command_topic, law_topic
from support.graph_digests import bag_digests, topic_payloads
from support.simulated_scenario import simulate

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
BIN = REPO / "ros_ws" / "bin"
FIXTURES = REPO / "tests" / "fixtures"
RUN_TIMEOUT_S = 300.0


def _south_scenario(path: Path) -> Path:
    """across_hosts.yaml with one process per node (the runner's recorder is `recorder`)."""
    spec = yaml.safe_load((FIXTURES / "across_hosts.yaml").read_text())
    spec["name"] = "south"
    spec["grouping"] = "processes"
    spec["record"], spec["report"] = True, False
    spec["nodes"]["plant"]["parameters"]["startup_wait_for"] = "recorder,monitor,supervisor"
    path.write_text(yaml.safe_dump(spec))
    return path


def _strip(digests: dict[str, dict[str, object]], namespace: str) -> dict[str, dict[str, object]]:
    """The digests by topic name with the namespace taken off; AssertionError for any topic
    that is not beneath it."""
    outside = [t for t in digests if not t.startswith(namespace + "/")]
    assert not outside, f"topics outside {namespace} in its bag: {outside}"
    return {t[len(namespace) :]: d for t, d in digests.items()}


@pytest.fixture(scope="module")
def two_bridges(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("namespaces")
    scenarios = {
        "north": FIXTURES / "digest_lockstep.yaml",
        "south": _south_scenario(root / "south.yaml"),
    }
    procs = {
        name: subprocess.Popen(
            [
                str(BIN / "bridge-run"),
                str(path),
                "--namespace",
                name,
                "--quiet",
                "--out",
                str(root / name),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )  # fmt: skip
        for name, path in scenarios.items()
    }
    deadline = time.monotonic() + RUN_TIMEOUT_S
    outputs = {}
    try:
        for name, proc in procs.items():
            outputs[name], _ = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    for name, proc in procs.items():
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{outputs[name]}"
        assert f"under namespace /{name}" in outputs[name], outputs[name]
    bags = {name: next((root / name).glob("*/bag")) for name in procs}
    bags["south_sim"] = root / "south_sim"
    simulate(scenarios["south"], bags["south_sim"])
    return bags


def test_north_under_its_namespace_equals_the_recorded_fingerprint(
    two_bridges: dict[str, Path],
) -> None:
    expected = json.loads((FIXTURES / "graph_digests.json").read_text())["topics"]
    got = _strip(bag_digests(two_bridges["north"]), "/north")
    assert contract.CLOCK_TOPIC in got and contract.DIAGNOSTICS_TOPIC in got
    got.pop(contract.DIAGNOSTICS_TOPIC)  # wall-clock figures (tests/test_graph_digests.py)
    assert sorted(got) == sorted(expected)
    changed = {
        t: (expected[t]["count"], got[t]["count"]) for t in expected if got[t] != expected[t]
    }
    assert not changed, f"north's topics that changed (recorded count, now): {changed}"


def test_south_under_its_namespace_equals_the_in_process_simulator(
    two_bridges: dict[str, Path],
) -> None:
    got = _strip(bag_digests(two_bridges["south"], align=4), "/south")
    expected = bag_digests(two_bridges["south_sim"], align=4)
    samples = [contract.CLOCK_TOPIC, contract.DECK_TOPIC, contract.WIND_TOPIC]
    topics = [*samples, *map(contract.anchorage_topic, CABLES), *map(command_topic, CABLES),
              *map(law_topic, CABLES)]  # fmt: skip
    assert expected[contract.DECK_TOPIC]["count"] > 500
    differ = {t: (expected[t]["count"], got.get(t, {}).get("count")) for t in topics
              if got.get(t) != expected[t]}  # fmt: skip
    assert not differ, f"south's topics that differ (simulator's count, recorded): {differ}"
    # its own monitor: the statuses of the simulator's monitor (the last one, at the run's end,
    # needs a deck sample after it and never comes)
    status = contract.MONITOR_STATUS_TOPIC
    recorded = topic_payloads(two_bridges["south"], "/south" + status, align=4)
    simulated = topic_payloads(two_bridges["south_sim"], status, align=4)
    # but for the last three (the fixture's monitor applies a sample 2 s of stamps after it)
    assert len(recorded) >= 3 and recorded == simulated[: len(recorded)], (
        len(recorded), len(simulated),
    )  # fmt: skip
    assert len(recorded) >= len(simulated) - 3
    assert got[contract.DIAGNOSTICS_TOPIC]["count"] > 0


def test_the_report_reads_a_namespaced_bag(two_bridges: dict[str, Path], tmp_path: Path) -> None:
    out = subprocess.run(
        [str(BIN / "bridge-report"), str(two_bridges["south"]), "-o", str(tmp_path / "report")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["namespace"] == "/south"
    assert summary["samples_per_topic"]["/south" + contract.DECK_TOPIC] > 500


def test_a_bad_namespace_is_refused_in_one_line(tmp_path: Path) -> None:
    out = subprocess.run(
        [str(BIN / "bridge-run"), "--namespace", "2nd-bridge", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0, out.stderr
    assert "namespace '2nd-bridge'" in out.stderr and "letters, digits" in out.stderr
    assert not any(tmp_path.iterdir()), "nothing was started"
