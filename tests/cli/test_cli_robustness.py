"""``exuwalker robustness``: bad input ends with one line and exit status 2 before the card is
computed (with --json, stdout is a JSON object naming the error); a small card runs."""
import json

import pytest

from exuwalker.cli import main


def _run(capsys, *argv):
    rc = main(["robustness", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("argv, names", [
    (("compass_gait", "--measures", "dmax"), "--measures"),
    (("compass_gait", "--slope", "91"), "--slope"),
    (("compass_gait", "--rough-terrain", "-0.01"), "--rough-terrain"),
    (("compass_gait", "--rough-terrain", "0.01", "--walks", "0"), "--rough-terrain"),
    (("compass_gait", "--walks", "10"), "--walks"),
    (("compass_gait", "--basin", "theta1"), "--basin"),
    (("compass_gait", "--basin", "theta1_dot", "theta9"), "theta9"),
    (("compass_gait", "--basin", "theta1_dot", "theta2_dot", "--basin-resolution", "0"), "--basin"),
    (("compass_gait", "--png", "x.png"), "--png"),
    (("no_such_model",), "no_such_model"),
])
def test_bad_input_one_line(capsys, argv, names):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and names in lines[0] and "Traceback" not in err


def test_no_stable_gait_json(capsys):
    rc, out, err = _run(capsys, "compass_gait", "--slope", "1", "--json")
    assert rc == 2
    d = json.loads(out)
    assert "no stable gait" in d["error"] and "1.000 deg" in d["error"]
    errors = [ln for ln in err.splitlines() if ln.startswith("exuwalker:")]
    assert len(errors) == 1 and errors[0].startswith("exuwalker: MODEL compass_gait: no stable gait")


def test_rough_terrain_bad_sigma_json(capsys):
    rc, out, err = _run(capsys, "compass_gait", "--rough-terrain", "-0.01", "--json")
    assert rc == 2 and "sigma" in json.loads(out)["error"] and "-0.01" in json.loads(out)["error"]


def test_rough_terrain_and_basin_json(capsys, tmp_path):
    rc, out, err = _run(capsys, "compass_gait", "--workers", "1", "--measures", "d_max", "--rough-terrain", "0.004",
                        "--walks", "3", "--max-steps", "5", "--basin", "theta1_dot", "theta2_dot",
                        "--basin-resolution", "3", "--basin-range", "-0.01", "0.01", "-0.01", "0.01",
                        "--png", str(tmp_path / "b.png"), "--basin-out", str(tmp_path / "b.json"), "--json")
    assert rc == 0, err
    d = json.loads(out)
    m = d["mfpt"]
    assert m["sigma"] == 0.004 and m["n_walks"] == 3 and m["method"] == "monte_carlo" and 0 <= m["mean"] <= 5
    assert m["censored"] + sum(m["failures"].values()) == 3
    b = d["basin"]
    assert b["resolution"] == [3, 3] and b["counts"]["converged"] >= 1       # the fixed point's cell
    assert (tmp_path / "b.png").stat().st_size > 0 and json.loads((tmp_path / "b.json").read_text())["outcome"][1][1] == "converged"


def test_small_card(capsys):
    rc, out, err = _run(capsys, "compass_gait", "--workers", "1", "--measures", "d_max", "--json")
    assert rc == 0
    d = json.loads(out)
    assert 0.005 < d["d_max"]["value"] < 0.05 and d["d_max"]["bracket"][0] == d["d_max"]["value"]
    assert d["I_max"] is None and d["gsn"] is None
