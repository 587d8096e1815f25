"""A grid axis over one element of a vector key, "SECTION.KEY[i]" (docs/sweep.md), through the sweep CLI.

An element axis gives the cases (and ids) that the whole-vector axis with those vectors gives, on a planar and
on a spatial robot; results.csv has a column per element axis; bad axes are one line, exit 2, nothing written.
"""
import csv
import json
from pathlib import Path

import pytest

from spacerobot.sweep.cli import main as sweep_main
from spacerobot.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
M = [1430.0, 35.0, 22.5, 21.9]  # the paper robot's masses (the default)


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def rows(out):
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_planar_element_axis_equals_the_whole_vector_axis(tmp_path, capsys):
    el = write(tmp_path, '[sim]\nT = 1.0\n[sweep.grid]\n"robot.masses[0]" = [1200.0, 1600.0]\n'
                         '"controller.epsilon" = [0.5, 5.0]\n', "el.toml")
    whole = write(tmp_path, '[sim]\nT = 1.0\n[sweep.grid]\n'
                            f'"robot.masses" = [{[1200.0] + M[1:]}, {[1600.0] + M[1:]}]\n'
                            '"controller.epsilon" = [0.5, 5.0]\n', "whole.toml")
    a, b = load_sweep(el), load_sweep(whole)
    assert [c.id for c in a.cases] == [c.id for c in b.cases] and len(a.cases) == 4
    assert [c.case.robot.masses for c in a.cases] == [(m0, *M[1:]) for m0 in (1200.0, 1600.0) for _ in range(2)]
    assert [c.case.model.masses for c in a.cases] == [c.case.robot.masses for c in a.cases]  # the model follows
    assert a.cases[0].inputs == {"robot.masses[0]": 1200.0, "controller.epsilon": [0.5, 0.5, 0.5]}
    assert sweep_main([str(el), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    r = rows(tmp_path / "out")
    assert [float(x["robot.masses[0]"]) for x in r] == [1200.0, 1200.0, 1600.0, 1600.0]
    assert [x["case_id"] for x in r] == [c.id for c in b.cases]
    # the element reached the plant: the row is the run of a config that sets the whole vector
    from spacerobot.study.case import run_case
    from spacerobot.study.config import parse

    direct = run_case(parse({"sim": {"T": 1.0}, "robot": {"masses": [1200.0] + M[1:]},
                             "controller": {"epsilon": 0.5}, "planner": {"mode": "paper"}}).cases[0]).summary
    assert float(r[0]["base_attitude_max_deviation"]) == direct["base_attitude_max_deviation"]
    assert float(r[0]["base_attitude_max_deviation"]) != float(r[2]["base_attitude_max_deviation"])
    resolved = (tmp_path / "out" / "sweep.resolved.toml").read_text()
    assert '"robot.masses[0]" = [1200.0, 1600.0]' in resolved
    assert [c.id for c in load_sweep(tmp_path / "out" / "sweep.resolved.toml").cases] == [c.id for c in a.cases]


def test_a_model_element_axis_leaves_the_plant(tmp_path):
    sw = load_sweep(write(tmp_path, '[sim]\nT = 1.0\n[sweep.grid]\n"model.masses[0]" = [1300.0]\n'))
    case = sw.cases[0].case
    assert case.model.masses == (1300.0, *M[1:]) and case.robot.masses == tuple(M)


def test_spatial_element_axis_through_the_cli(tmp_path):
    """Link 1's izz (robot.inertias[11]) of the satellite arm: the other 47 elements as the base's."""
    base = ROOT / "examples" / "spatial_rns.toml"
    head = f'[sweep]\nbase = "{base}"\ncase = "adc_on"\n[sim]\nT = 0.3\n'
    el = write(tmp_path, head + '[sweep.grid]\n"robot.inertias[11]" = [0.03, 0.09]\n', "el.toml")
    sw = load_sweep(el)
    nominal = list(sw.base_tables["robot"]["inertias"])
    vectors = []
    for v in (0.03, 0.09):
        vec = list(nominal)
        vec[11] = v
        vectors.append(vec)
    whole = write(tmp_path, head + f'[sweep.grid]\n"robot.inertias" = {vectors}\n', "whole.toml")
    assert [c.id for c in sw.cases] == [c.id for c in load_sweep(whole).cases]
    for c, vec in zip(sw.cases, vectors):
        assert list(c.case.robot.inertias) == vec and c.case.robot.params.links[0].inertia[5] == vec[11]
    assert sweep_main([str(el), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    r = rows(tmp_path / "out")
    assert [float(x["robot.inertias[11]"]) for x in r] == [0.03, 0.09] and {x["status"] for x in r} == {"ok"}
    info = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert info["statuses"] == {"ok": 2}


@pytest.mark.parametrize("axis, values, message", [
    ('"robot.masses[4]"', "[1.0]", 'sweep.grid."robot.masses[4]": robot.masses has 4 values in the base '
                                    '(elements 0..3), so there is no element 4'),
    ('"robot.masses[-1]"', "[1.0]", 'sweep.grid."robot.masses[-1]": the element index must be a whole number >= 0'),
    ('"robot.masses[x]"', "[1.0]", 'sweep.grid."robot.masses[x]": the element index must be a whole number >= 0'),
    ('"sim.h[0]"', "[0.01]", 'sweep.grid."sim.h[0]": sim.h is not a vector key, so it has no elements to sweep'),
    ('"robot.masses[0]"', '["heavy"]', 'sweep.grid."robot.masses[0]": an element takes one finite number per case'),
    ('"robot.masse[0]"', "[1.0]", "sweep.grid.\"robot.masse[0]\": unknown key 'robot.masse'"),
])
def test_bad_element_axes_are_one_line_exit_2(tmp_path, capsys, axis, values, message):
    sw = write(tmp_path, f"[sim]\nT = 1.0\n[sweep.grid]\n{axis} = {values}\n")
    assert sweep_main([str(sw), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_a_key_swept_whole_and_by_element_is_refused(tmp_path, capsys):
    both = write(tmp_path, f'[sim]\nT = 1.0\n[sweep.grid]\n"robot.masses" = [{M}]\n"robot.masses[0]" = [1.0]\n')
    assert sweep_main([str(both), "--out", str(tmp_path / "o1"), "--quiet"]) == 2
    assert "robot.masses\" is also a grid axis; sweep a key (or an element) one way only" in capsys.readouterr().err
    both = write(tmp_path, f'[sim]\nT = 1.0\n[sweep.grid]\n"robot.masses[0]" = [1.0]\n"robot.masses" = [{M}]\n')
    assert sweep_main([str(both), "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    assert "an element of robot.masses is also a grid axis" in capsys.readouterr().err
    mc = write(tmp_path, '[sim]\nT = 1.0\n[sweep.grid]\n"robot.masses[0]" = [1300.0]\n[sweep.monte_carlo]\n'
                         'samples = 2\nseed = 1\n[sweep.monte_carlo.vary."robot.masses"]\ndist = "uniform"\n'
                         'low = -0.1\nhigh = 0.1\nrelative = true\n')
    assert sweep_main([str(mc), "--out", str(tmp_path / "o3"), "--quiet"]) == 2
    assert 'sweep.monte_carlo.vary."robot.masses": also a grid axis' in capsys.readouterr().err
    two = load_sweep(write(tmp_path, '[sim]\nT = 1.0\n[sweep.grid]\n"robot.masses[0]" = [1300.0]\n'
                                     '"robot.masses[2]" = [20.0, 25.0]\n'))  # two elements of one key: fine
    assert [c.case.robot.masses for c in two.cases] == [(1300.0, 35.0, 20.0, 21.9), (1300.0, 35.0, 25.0, 21.9)]
