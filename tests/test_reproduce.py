"""Table 3 reproduction: the physics-implied results must hold, and the JSON has the documented shape."""

from __future__ import annotations

import json

import pytest

from tracksim.cli import main
from tracksim.studies import reproduce


@pytest.fixture(scope="module")
def table():
    # The kinematic simulation is deterministic: one run per cell gives the k = 5 metrics exactly (mSTD = 0).
    return reproduce.table3(runs=1)


#: `tracksim reproduce table3 --json` of the default reconstruction (mRMS [m]); cells may move by 2 % at most.
TABLE3_PINNED_MRMS_M = {
    "morin": {"ideal": 0.0025742, "outward": 0.27045, "forward": 0.074622, "combined": 0.19158},
    "adrc": {"ideal": 0.0025079, "outward": 0.0037243, "forward": 0.075019, "combined": 0.058131},
    "hbz": {"ideal": 0.010323, "outward": 0.12297, "forward": 0.074605, "combined": 0.1765},
}


def test_table3_cells_stay_within_two_percent_of_the_pinned_values(table):
    """A regression gate on every cell: a change of the maths that moves any cell by more than 2 % fails."""
    for controller, cells in TABLE3_PINNED_MRMS_M.items():
        for condition, pinned in cells.items():
            cell = table.cells[controller][condition]
            assert cell["cross_track_mrms_m"] == pytest.approx(pinned, rel=0.02), (controller, condition)
            assert cell["cross_track_mstd_m"] < 1e-12, (controller, condition)


def test_physics_of_the_conditions_holds(table):
    m = {c: {k: table.cells[c][k]["cross_track_mrms_m"] for k in reproduce.CONDITIONS} for c in reproduce.CONTROLLERS}
    assert all(m[c]["ideal"] < 0.05 for c in reproduce.CONTROLLERS)
    assert m["adrc"]["outward"] < m["morin"]["outward"] / 3
    forward = [m[c]["forward"] for c in reproduce.CONTROLLERS]
    assert max(forward) <= 2 * min(forward)
    assert not table.diverged()


def test_default_reconstruction_reproduces_the_papers_findings(table):
    findings = reproduce.paper_findings(table)
    assert all(findings.values()), {k: v for k, v in findings.items() if not v}


def test_identical_runs_have_zero_spread():
    cell = reproduce.run_cell("hbz", "combined", reproduce.RECONSTRUCTIONS[reproduce.DEFAULT_RECONSTRUCTION], runs=2)
    assert cell[0].trajectory["cross_track_error_m"].tolist() == cell[1].trajectory["cross_track_error_m"].tolist()


def test_cli_json_has_every_cell(tmp_path, capsys):
    out = tmp_path / "t3.json"
    assert main(["reproduce", "table3", "--runs", "1", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "tracksim" in printed and "paper" in printed and "all runs finished" in printed
    data = json.loads(out.read_text())
    assert set(data) == {"morin", "adrc", "hbz"}
    for conds in data.values():
        assert set(conds) == {"ideal", "outward", "forward", "combined"}
        for cell in conds.values():
            assert set(cell) == {"mrms", "mstd", "paper_mrms"}
    assert data["morin"]["outward"]["paper_mrms"] == 0.317
