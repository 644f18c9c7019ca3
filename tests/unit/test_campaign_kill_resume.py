"""SIGKILL at random moments, resume, several times: the same cube, no task lost, no finished
task run again (checked with the ledger's log of task starts and result writes)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time

from _campaign_fixtures import SWIMHPC, assert_same_cube, cube_of, write_campaign

from swimhpc.campaign.spec import load_campaign
from swimhpc.execution.faults import ENV
from swimhpc.execution.session import run_campaign
from swimhpc.storage import ledger
from swimhpc.storage.status import status


def test_kill_and_resume(tmp_path):
    ref = write_campaign(tmp_path / "ref")
    run_campaign(load_campaign(ref), workers=2, quiet=True)
    reference = cube_of(ref)

    campaign = write_campaign(tmp_path / "killed")
    out = campaign.parent / "out"
    env = dict(os.environ, **{ENV: json.dumps([{"fault": "sleep:0.08"}])})
    rng = random.Random(4)
    kills = 0
    for attempt in range(6):
        proc = subprocess.Popen(SWIMHPC + ["run", str(campaign), "--workers", "2", "--quiet"],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        # wait until this run writes results, then kill it at a random moment
        before = len(ledger.scan(out).records) if out.exists() else 0
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(ledger.scan(out, verify=False).records) > before:
                break
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 0.3))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait(timeout=60)
        if status(load_campaign(campaign))["complete"]:
            break
    assert kills >= 3
    final = run_campaign(load_campaign(campaign), workers=2, quiet=True)
    assert status(load_campaign(campaign))["complete"]
    assert_same_cube(cube_of(campaign), reference)

    scan = ledger.scan(out)
    assert len(scan.records) == 21  # no task lost
    for tid, writes in scan.writes.items():
        assert len(writes) == 1, tid  # written once
        assert max(scan.starts.get(tid, [0.0])) <= writes[0], f"{tid} ran again after it finished"
    assert final.ran == 21 - final.already_done
