"""Model files as a user writes them (issue 37, class 4): YAML merge keys refused (not
silently merged or dropped), malformed foot.points and foot CSVs reported with the file and
the problem, through the CLI in a temporary folder (one line, exit status 2)."""
import pytest
import yaml

from exuwalker.cli import main
from exuwalker.walker.params import ModelError, load_yaml_text
from conftest import NOMINAL


@pytest.mark.parametrize("text, where", [
    ("name: x\n<<: {gravity: 5.0}\n", "line 2"),
    ("hip: {<<: {mass: 1.0}, inertia: 0.0}\n", "hip"),
    ("a:\n  - {<<: [{b: 1}], c: 2}\n", "a.0"),
])
def test_merge_keys_are_refused(text, where):
    with pytest.raises(ModelError) as e:
        load_yaml_text(text, "m.yaml")
    msg = str(e.value)
    assert "merge keys are not supported" in msg and where in msg and "\n" not in msg


def _model_with_foot(tmp_path, foot):
    d = yaml.safe_load(NOMINAL.read_text())
    d["foot"] = foot
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


def _run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("points, expect", [
    ([[0, -0.3], [0.1], [0.2, -0.29]], "foot.points.1 must have 2 items, got [0.1]"),
    ([[0, -0.3], [0.1, -0.28, 0.0], [0.2, -0.29]], "foot.points.1 must have 2 items"),
    ([[0, -0.3], "x"], "foot.points.1 must be a list"),
])
def test_malformed_foot_points_name_the_point(tmp_path, capsys, points, expect):
    rc, out, err = _run(capsys, "simulate", str(_model_with_foot(tmp_path, {"type": "points", "points": points})),
                        "--steps", "1")
    assert rc == 2 and expect in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("content, expect", [
    ("", "no points"),
    ("# only a comment\n\n", "no points"),
    ("x\n0.1\n0.2\n", "line 2 has 1 column, expected 2"),
    ("x,y,z\n0.1,-0.27,1\n0.2,-0.27,1\n", "line 2 has 3 columns, expected 2"),
    ("x,y\n0.1,-0.27\nabc,1\n", "line 3 must be two numbers"),
    ("x,y\n0.1,-0.27\n0.1,nan\n", "line 3 must be finite numbers"),
])
def test_bad_foot_csv_names_the_file_and_the_problem(tmp_path, capsys, content, expect):
    (tmp_path / "sole.csv").write_text(content)
    rc, out, err = _run(capsys, "simulate", str(_model_with_foot(tmp_path, {"type": "points", "file": "sole.csv"})),
                        "--steps", "1")
    assert rc == 2 and "foot.file" in err and "sole.csv" in err and expect in err, err
    assert err.count("\n") == 1
