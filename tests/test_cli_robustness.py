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
    (("compass_gait", "--rough-terrain", "0.01"), "--rough-terrain"),
    (("compass_gait", "--basin", "theta1"), "--basin"),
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
    assert err.strip().splitlines()[-1].startswith("exuwalker: MODEL compass_gait: no stable gait")


def test_rough_terrain_hook_json(capsys):
    rc, out, err = _run(capsys, "compass_gait", "--rough-terrain", "0.01", "--json")
    assert rc == 2 and "--rough-terrain" in json.loads(out)["error"]


def test_small_card(capsys):
    rc, out, err = _run(capsys, "compass_gait", "--workers", "1", "--measures", "d_max", "--json")
    assert rc == 0
    d = json.loads(out)
    assert 0.005 < d["d_max"]["value"] < 0.05 and d["d_max"]["bracket"][0] == d["d_max"]["value"]
    assert d["I_max"] is None and d["gsn"] is None
