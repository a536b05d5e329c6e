"""The graph's behaviour is pinned: a short lockstep run of the whole graph (plant, supervisor,
four tendons with dither, monitor; seed 1) gives, topic by topic, the same serialized messages as
the run recorded in tests/fixtures/graph_digests.json before the system layer was restructured.
The same run with the loop and its observers in two processes (grouping loop_and_observers)
gives the same messages again.

/diagnostics is left out: its statuses carry wall-clock figures (callback timing, rates), which
differ between any two runs. Every other topic depends on simulated time only.

To record the digests anew (only after a change that is meant to change behaviour, and say so in
the commit):  ros_ws/bin/bridge-run tests/fixtures/digest_lockstep.yaml --out /tmp/d --quiet
and then   python tests/support/graph_digests.py /tmp/d/*/bag
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import yaml

from bridge_graph.contract import DIAGNOSTICS_TOPIC, MONITOR_STATUS_TOPIC
from support.graph_digests import bag_digests, topic_payloads

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
RUN = REPO / "ros_ws" / "bin" / "bridge-run"
FIXTURES = REPO / "tests" / "fixtures"


def run_bag(scenario: Path, out_dir: Path) -> Path:
    """Run a scenario with bridge-run; its bag."""
    out = subprocess.run(
        [str(RUN), str(scenario), "--out", str(out_dir), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    (bag,) = out_dir.glob("*/bag")
    # every node the plant waits for at start was ready in time (with a supervisor whose
    # readiness poll ran on its simulated clock, the plant once waited out startup_wait_s)
    logs = "".join(p.read_text() for p in bag.parent.glob("logs/*.log"))
    assert "starting without" not in logs and "starting before" not in logs, logs[-2000:]
    return bag


@pytest.fixture(scope="module")
def single_process_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bag of the pinned run (single_process grouping)."""
    return run_bag(FIXTURES / "digest_lockstep.yaml", tmp_path_factory.mktemp("single"))


def test_lockstep_run_gives_the_recorded_messages(single_process_bag: Path) -> None:
    expected = json.loads((FIXTURES / "graph_digests.json").read_text())["topics"]
    got = bag_digests(single_process_bag)
    got.pop(DIAGNOSTICS_TOPIC, None)
    assert sorted(got) == sorted(expected)
    changed = {
        t: (expected[t]["count"], got[t]["count"]) for t in expected if got[t] != expected[t]
    }
    assert not changed, f"topics whose messages changed (recorded count, now): {changed}"


def test_the_loop_and_its_observers_in_two_processes_give_the_same_messages(
    single_process_bag: Path, tmp_path: Path
) -> None:
    """grouping loop_and_observers: the plant, supervisor and tendons in one node group, the
    monitor and the recorder in another; the plant waits for the observers at start and for
    the recorder's progress. Every topic holds the same messages (CDR padded to 4 bytes: a
    message serialized for another process may carry its trailing padding). The monitor gets
    its commands from the other process, later than their samples: it applies a sample 2 s of
    sample time after it (reorder_lag_s); stopped at the end of the run, the observers' group
    applies what the monitor still holds, so its statuses are those of the single process, the
    last ones included."""
    data = yaml.safe_load((FIXTURES / "digest_lockstep.yaml").read_text())
    data["grouping"] = "loop_and_observers"
    data["nodes"]["monitor"]["parameters"]["reorder_lag_s"] = 2.0
    scenario = tmp_path / "digest_loop_and_observers.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    bag = run_bag(scenario, tmp_path / "out")
    (run,) = (tmp_path / "out").glob("*/")
    assert sorted(p.name for p in (run / "logs").glob("*.log")) == ["observers.log", "plant.log"]
    got, expected = bag_digests(bag, align=4), bag_digests(single_process_bag, align=4)
    for d in (got, expected):
        d.pop(DIAGNOSTICS_TOPIC, None)
        d.pop(MONITOR_STATUS_TOPIC)
    assert sorted(got) == sorted(expected)
    differ = {t: (expected[t]["count"], got[t]["count"]) for t in expected if got[t] != expected[t]}
    assert not differ, f"topics that differ (single process's count, this run's): {differ}"
    recorded = topic_payloads(bag, MONITOR_STATUS_TOPIC, align=4)
    reference = topic_payloads(single_process_bag, MONITOR_STATUS_TOPIC, align=4)
    assert len(recorded) == len(reference) and recorded == reference
