"""Study files: validation with key paths, resolution against the model, the output folder rules."""

import os
from pathlib import Path

import numpy as np
import pytest

from placement.campaign.folder import outputs
from placement.campaign.study.reader import load_study
from placement.errors import StudyError
from vgtcore import VGTError, load_model

from repo import MODELS


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def study_text(extra="", model=MODELS / "warren8.toml", head=""):
    return f'{head}name = "t"\nmodel = "{model.as_posix()}"\n{extra}'


def error_of(path):
    with pytest.raises(StudyError) as info:
        load_study(path)
    return str(info.value)


def test_error_class_is_a_vgt_error():
    assert issubclass(StudyError, VGTError)


def test_minimal_study_takes_the_defaults(tmp_path):
    s = load_study(write(tmp_path, study_text()))
    model = load_model(MODELS / "warren8.toml")
    assert s.links == (1,) and s.objective == "energy" and s.aggregate == "max"
    assert s.methods == ("ga",) and s.seed == 0 and s.n_jobs == 1 and s.backend == "loky"
    assert s.configurations.kind == "model" and s.configurations.count == 1
    # no load section: every load case of the model is a load set of factor 1
    assert [l.name for l in s.loads] == list(model.load_names)
    assert all(l.cases == {l.name: 1.0} for l in s.loads)
    np.testing.assert_array_equal(s.candidates, model.rods_of_kind("rod"))
    assert s.output_folder() == Path("results") / "t"


@pytest.mark.parametrize("extra, expected", [
    ('[ga]\npopulation = "40"\n', 'ga.population: expected an integer, got "40"'),
    ('colour = 3\n', "colour: unknown key"),
    ('[ga]\npopulaton = 4\n', "ga.populaton: unknown key"),
    ('links = "2"\n', 'links: expected an integer, got "2"'),
    ('links = [3, 1]\n', "links: [first, last] with last < first"),
    ('links = [1, 2, 3]\n', "links: expected an integer u or [first, last]"),
    ('links = 40\n', "links: u = 40 is more than the 33 candidate rods"),
    ('objective = "weight"\n',
     'objective: expected one of energy, points, component, got "weight"'),
    ('aggregate = 1\n', "aggregate: expected one of max, mean, got 1"),
    ('methods = ["ga", "annealing"]\n', 'methods[1]: expected one of ga, exhaustive'),
    ('methods = "ga"\n', 'methods: expected a list, got "ga"'),
    ('seed = 1.5\n', "seed: expected an integer, got 1.5"),
    ('n_jobs = 0\n', "n_jobs: expected a nonzero integer"),
    ('backend = "mpi"\n', 'backend: expected one of loky, threading, dask, got "mpi"'),
    ('methods = ["exhaustive"]\n[ga]\npopulation = 4\n', "ga: settings of a method that"),
    ('[ga]\nmutation = true\n', "ga.mutation: expected a number, got true"),
    ('candidates = ["d3", "nope"]\n', 'candidates[1]: unknown rod "nope"'),
    ('candidates = { kinds = ["bar"] }\n', 'candidates.kinds[0]: expected one of rod'),
    ('loads = ["F9"]\n', 'loads[0]: unknown load case "F9"'),
    ('[[loads]]\nname = "x"\ncases = { F1 = "2" }\n',
     'loads[0].cases.F1: expected a number, got "2"'),
    ('[[loads]]\ncases = { F7 = 1.0 }\n', 'loads[0].cases.F7: unknown load case "F7"'),
    ('[configurations]\ngrid = { d3 = [0.1] }\n', 'configurations.grid.d3: rod "d3"'),
    ('[configurations]\nsequence = []\n', "configurations.sequence: give at least one setting"),
    ('[configurations]\nfiles = ["nope.toml"]\n',
     'configurations.files[0]: no such file "nope.toml"'),
    ('[configurations]\nwhirl = 1\n', "configurations.whirl: unknown key"),
    ('[configurations]\n', "configurations: give exactly one of files, grid, sequence, trajectory"),
    ('[configurations.trajectory]\nnode = "Q"\npoints = [[0.0, 0.0]]\n',
     'configurations.trajectory.node: unknown node "Q"'),
    ('[configurations.trajectory]\nnode = "B3"\npoints = [[0.0]]\n',
     "configurations.trajectory.points[0]: expected 2 coordinates, got 1"),
])
def test_faults_are_one_line_with_the_key_path(tmp_path, extra, expected):
    path = write(tmp_path, study_text(extra))
    message = error_of(path)
    assert message.startswith(f"{path}: ")
    assert expected in message
    assert "\n" not in message


def test_model_paths_are_relative_to_the_study_file(tmp_path):
    sub = tmp_path / "deep"
    sub.mkdir()
    (sub / "m.toml").write_text((MODELS / "warren8.toml").read_text())
    path = write(sub, 'model = "m.toml"\n')
    assert load_study(path).model.n_rods == 33
    message = error_of(write(tmp_path, 'model = "m.toml"\n', "other.toml"))
    assert 'model: no such file "m.toml"' in message


def test_a_missing_model_key_and_a_broken_model_are_reported(tmp_path):
    assert "model: missing" in error_of(write(tmp_path, 'name = "x"\n'))
    bad = write(tmp_path, 'name = "m"\ndim = 4\n', "bad.toml")
    message = error_of(write(tmp_path, f'model = "{bad.name}"\n'))
    assert message.startswith(f"{tmp_path / 's.toml'}: model: ") and "dim must be 2 or 3" in message


def test_not_toml_is_reported(tmp_path):
    message = error_of(write(tmp_path, "name = = 1\n"))
    assert "not valid TOML" in message and "\n" not in message


def test_load_sets_scale_and_combine_cases(tmp_path):
    text = study_text('[[loads]]\nname = "both"\ncases = { F1 = 2.0, F2 = -0.5 }\n'
                      '[[loads]]\ncases = { F1 = 1.0 }\n')
    s = load_study(write(tmp_path, text))
    model = s.model
    assert [l.name for l in s.loads] == ["both", "F1"]
    np.testing.assert_allclose(s.loads[0].vector(model),
                               2 * model.load_vector("F1") - 0.5 * model.load_vector("F2"))


def test_grid_is_a_product_in_one_step_order(tmp_path):
    text = study_text('[configurations]\ngrid = { a1 = { steps = 3 }, a2 = [0.5, 0.7], '
                      'a3 = [0.6, 0.8] }\n', model=MODELS / "fig7.toml")
    s = load_study(write(tmp_path, text))
    settings = s.configurations.settings
    model = s.model
    a1 = np.linspace(model.min_length[model.rod_index("a1")],
                     model.max_length[model.rod_index("a1")], 3)
    assert len(settings) == 12
    got = {tuple(d.values()) for d in settings}
    assert got == {(x, y, z) for x in a1 for y in (0.5, 0.7) for z in (0.6, 0.8)}
    for prev, nxt in zip(settings, settings[1:]):       # consecutive settings: one actuator moves
        assert sum(prev[k] != nxt[k] for k in prev) == 1


def test_grid_lengths_outside_the_stroke_are_refused(tmp_path):
    text = study_text('[configurations]\ngrid = { a1 = [0.2] }\n', model=MODELS / "fig7.toml")
    assert "configurations.grid.a1[0]: length 0.2 is outside the stroke [0.5, 1.5]" \
        in error_of(write(tmp_path, text))


def test_node_coordinate_files_must_give_every_node(tmp_path):
    model = load_model(MODELS / "warren8.toml")
    nodes = "\n".join(f"{n} = [{x}, {y}]" for n, (x, y) in zip(model.node_ids, model.coords))
    write(tmp_path, f"[nodes]\n{nodes}\n", "m1.toml")
    write(tmp_path, "[nodes]\n" + "\n".join(nodes.splitlines()[1:]) + "\n", "m2.toml")
    ok = load_study(write(tmp_path, study_text('[configurations]\nfiles = ["m1.toml"]\n')))
    assert ok.configurations.files == (tmp_path / "m1.toml",)
    assert tmp_path / "m1.toml" in ok.inputs
    message = error_of(write(tmp_path, study_text('[configurations]\nfiles = ["m2.toml"]\n')))
    assert message.startswith(f"{tmp_path / 'm2.toml'}: nodes: node \"B0\"")


def test_points_objective_needs_precision_points(tmp_path):
    model = load_model(MODELS / "warren8.toml")
    text = (MODELS / "warren8.toml").read_text().split("precision_points = [")[0]
    write(tmp_path, text, "nopoints.toml")
    message = error_of(write(tmp_path, 'model = "nopoints.toml"\nobjective = "points"\n'))
    assert 'objective: "points" needs precision points' in message
    assert model.precision_points


# ---------------------------------------------------------------------------------------
# output folder rules and atomic writes
# ---------------------------------------------------------------------------------------

def test_atomic_write_failure_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "placements.csv"
    outputs.write_text(target, "old\n")

    def broken(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        outputs.write_text(target, "new\n")
    monkeypatch.undo()
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["placements.csv"]  # no temp file left


def test_atomic_write_interrupted_while_writing_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    outputs.write_json(target, {"a": 1})
    real_fsync = os.fsync

    def interrupted(fd):
        raise KeyboardInterrupt
    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_json(target, {"a": 2})
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert target.read_text() == '{\n  "a": 1\n}\n'
    assert len(list(tmp_path.iterdir())) == 1


def test_output_folder_rules(tmp_path):
    out = tmp_path / "res"
    h = {"s.toml": "abc"}
    ckpt, resuming = outputs.prepare_output(out, h)
    assert not resuming and not out.exists()     # nothing changes before the first save
    ckpt.save_json("configurations", {})
    assert ckpt.exists()
    # an unfinished run (checkpoint present) is refused without --resume / --force
    with pytest.raises(outputs.OutputError, match="unfinished run"):
        outputs.prepare_output(out, h)
    # resume with the same inputs continues; with changed inputs it is refused
    assert outputs.prepare_output(out, h, resume=True)[1]
    with pytest.raises(outputs.OutputError, match="s.toml changed since the checkpoint"):
        outputs.prepare_output(out, {"s.toml": "abd"}, resume=True)
    # a finished run (outputs, no checkpoint) is refused, --resume has nothing to resume
    ckpt.clear()
    outputs.write_text(out / "placements.csv", "x\n")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(outputs.OutputError, match="outputs of an earlier run"):
        outputs.prepare_output(out, h)
    with pytest.raises(outputs.OutputError, match="nothing to resume"):
        outputs.prepare_output(out, h, resume=True)
    # --force removes the campaign's own files only, and only when the run saves its first
    # product
    ckpt = outputs.prepare_output(out, h, force=True)[0]
    assert (out / "placements.csv").exists()
    ckpt.save_npz("configurations", coords=np.zeros(1))
    assert not (out / "placements.csv").exists() and (out / "notes.txt").exists()
    # the run's settings that no file holds are compared on resume like the files
    ckpt = outputs.prepare_output(out, h, force=True, settings={"refine": None})[0]
    ckpt.save_json("configurations", {})
    with pytest.raises(outputs.OutputError, match='written with refine = null, this run has '
                                                  '{"rounds": 2}'):
        outputs.prepare_output(out, h, resume=True, settings={"refine": {"rounds": 2}})


def test_candidates_in_model_order_whatever_the_list_order(tmp_path):
    s = load_study(write(tmp_path, study_text('candidates = ["t4", "b5", "d3"]\n')))
    model = s.model
    np.testing.assert_array_equal(s.candidates, np.sort(model.rod_indices(["t4", "b5", "d3"])))


def test_a_reduced_model_that_does_not_fit_is_refused(tmp_path):
    text = (f'model = "{(MODELS / "vgt4.toml").as_posix()}"\n'
            f'reduced = "{(MODELS / "fig7.toml").as_posix()}"\n')
    message = error_of(write(tmp_path, text))
    assert message.startswith(f"{tmp_path / 's.toml'}: reduced: ") and "\n" not in message
