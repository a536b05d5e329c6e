"""The graph's behaviour is pinned: a short lockstep run of the whole graph (plant, supervisor,
four tendons with dither, monitor; seed 1) gives, topic by topic, the same serialized messages as
the run recorded in tests/fixtures/graph_digests.json before the system layer was restructured.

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

from bridge_graph.contract import DIAGNOSTICS_TOPIC
from support.graph_digests import bag_digests

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
RUN = REPO / "ros_ws" / "bin" / "bridge-run"
FIXTURES = REPO / "tests" / "fixtures"


def test_lockstep_run_gives_the_recorded_messages(tmp_path: Path) -> None:
    expected = json.loads((FIXTURES / "graph_digests.json").read_text())["topics"]
    out = subprocess.run(
        [str(RUN), str(FIXTURES / "digest_lockstep.yaml"), "--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    (bag,) = tmp_path.glob("*/bag")
    got = bag_digests(bag)
    got.pop(DIAGNOSTICS_TOPIC, None)
    assert sorted(got) == sorted(expected)
    changed = {
        t: (expected[t]["count"], got[t]["count"]) for t in expected if got[t] != expected[t]
    }
    assert not changed, f"topics whose messages changed (recorded count, now): {changed}"
