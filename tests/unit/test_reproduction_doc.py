"""docs/REPRODUCTION.md quotes docs/figures/paper/results.json (written by docs/reproduce.py):
every key it names exists there, and every headline (bold) number of a row that names keys
is one of those keys' values at the precision written. The README's rise thresholds are the
same entries. A rerun of docs/reproduce.py that moves a number fails this test until the text
is updated."""

from __future__ import annotations

import fnmatch
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "REPRODUCTION.md").read_text()
RESULTS = json.loads((ROOT / "docs" / "figures" / "paper" / "results.json").read_text())
MISSING = object()


def resolve(path: str) -> list:
    """The values at a dotted key path; a '*' in the first part matches several keys."""
    head, *rest = path.split(".")
    found = []
    for key in sorted(k for k in RESULTS if fnmatch.fnmatchcase(k, head)):
        node = RESULTS[key]
        for part in rest:
            node = node.get(part, MISSING) if isinstance(node, dict) else MISSING
        found.append(node)
    return found


#: backticked names that are not entries: functions of swimhpc.analysis.paper (the entry
#: "paper" holds the paper's own values)
FUNCTIONS = ("paper.rise_threshold", "paper.extrema", "paper.estimate_campaign_cost",
             "paper.task_table")


def cited_keys(text: str) -> list[str]:
    """Backticked names whose first part names an entry of results.json."""
    out = []
    for name in re.findall(r"`([A-Za-z0-9_.*\-]+)`", text):
        head = name.split(".")[0]
        if (any(fnmatch.fnmatchcase(k, head) for k in RESULTS) and name not in FUNCTIONS
                and not name.endswith((".toml", ".png", ".json"))):
            out.append(name)
    return out


def numbers(value) -> list[float]:
    """Every number in an entry, including numeric dict keys (grid points)."""
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            try:
                out.append(float(str(k).split("=")[-1]))
            except ValueError:
                pass
            out += numbers(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            out += numbers(v)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        out.append(float(value))
    return out


def written_as(x: float, text: str) -> bool:
    """``x`` rounds to the number ``text`` (same significant digits, ±half a unit)."""
    t = text.replace("−", "-")
    value = float(t)
    mantissa = re.sub(r"[eE].*", "", t).lstrip("+-").replace(".", "").lstrip("0") or "0"
    if value == 0.0:
        return abs(x) < 1e-12
    unit = 10 ** (math.floor(math.log10(abs(value))) - max(1, len(mantissa)) + 1)
    return any(abs(c - value) <= 0.5 * unit * (1 + 1e-9) for c in (x, -x))


def test_every_cited_key_exists():
    missing = [k for k in cited_keys(DOC) if not resolve(k) or all(v is MISSING
                                                                    for v in resolve(k))]
    assert not missing, f"docs/REPRODUCTION.md names keys absent from results.json: {missing}"


ROWS = [line for line in DOC.splitlines() if line.startswith("|") and "**" in line
        and cited_keys(line)]


@pytest.mark.parametrize("row", ROWS, ids=lambda r: r.split("|")[1].strip()[:40])
def test_bold_numbers_are_their_keys_values(row):
    values = [x for k in cited_keys(row) for v in resolve(k) for x in numbers(v)]
    for bold in re.findall(r"\*\*([^*]+)\*\*", row):
        for tok in re.findall(r"[−\-]?\d+(?:\.\d+)?(?:e[−\-]?\d+)?", bold):
            assert any(written_as(x, tok) for x in values), (
                f"**{bold}** ({tok}) is none of the values of {cited_keys(row)}")


def test_the_readme_thresholds_are_the_reproduction_entries():
    readme = (ROOT / "README.md").read_text()
    up = RESULTS["fig3b_graded_up15_written"]["threshold"]
    pair = RESULTS["fig3b_graded_up15_pair"]["threshold"]
    assert f"rises above {round(up)} v_s" in readme
    assert f"or {round(pair)} v_s with the pair spring convention" in readme
    assert RESULTS["fig3b_rise_up15"]["current"]["threshold"] is None
    assert max(map(float, RESULTS["fig3b_rise_up15"]["current"]["v_n_over_v_s"])) == 400.0


def test_the_check_catches_a_wrong_number():
    row = "| x | 1 | **186** — `fig3b_rise_up15.retarded` | |"
    with pytest.raises(AssertionError):
        test_bold_numbers_are_their_keys_values(row)
    assert written_as(185.378, "185") and not written_as(185.378, "186")
    assert written_as(0.0269, "0.0269") and written_as(-2.09e-2, "−2.09e-2")
