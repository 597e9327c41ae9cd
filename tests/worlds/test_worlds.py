import copy
import json

import numpy as np
import pytest

from jaxtraj.worlds import WorldError, available_worlds, load_world, world_from_dict

ALL = ["columns", "forest", "orchard", "random_columns", "random_spheres", "simple", "simple2", "simple3", "walls"]


def raw(name):
    from jaxtraj.worlds import data_dir

    return json.loads((data_dir() / f"{name}.json").read_text())


def test_all_paper_worlds_are_shipped():
    assert available_worlds() == ALL


@pytest.mark.parametrize("name", ALL)
def test_world_matches_its_file(name):
    w = load_world(name)
    data = raw(name)
    assert w.dimension == data["dimension"] and w.grid.shape == tuple(data["grid_shape"])
    assert len(w.obstacle_centres) == data["n_unique_obstacles"]
    centres = np.unique(np.asarray(data["metric"]["obstacle_centres_m"]), axis=0)
    np.testing.assert_allclose(np.sort(w.obstacle_centres, axis=0), np.sort(centres, axis=0), atol=1e-12)
    np.testing.assert_allclose(w.start, data["metric"]["start_m"])
    np.testing.assert_allclose(w.goal, data["metric"]["goal_m"])
    np.testing.assert_allclose(w.keep_out_radius, w.obstacle_radius + w.safe_radius)
    np.testing.assert_allclose(w.safe_radius, 0.07172)
    stored = np.asarray(data["metric"]["lazy_theta_path_m"])
    np.testing.assert_allclose(w.cells_to_metres(w.lazy_theta_path_cells), stored, atol=1e-12)
    np.testing.assert_allclose(w.metres_to_cells(w.cells_to_metres(w.start_cell)), w.start_cell)


def test_duplicated_obstacles_are_merged():
    w = load_world("forest")
    assert raw("forest")["n_obstacles"] == 617 and len(w.obstacle_cells) == 554


def test_unknown_world_names_the_choices():
    with pytest.raises(WorldError, match="unknown world 'nowhere'.*simple2"):
        load_world("nowhere")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.pop("grid"), "missing field 'grid'"),
        (lambda d: d.update(dimension=4), "'dimension' must be 2 or 3"),
        (lambda d: d.update(grid_shape=[3, 3]), "'grid_shape' says"),
        (lambda d: d.update(start=[99, 0]), "'start' has cells outside the grid"),
        (lambda d: d.update(start=[2, 2]), "start cell \\[2, 2\\] is blocked"),
        (lambda d: d["metric"].update(keep_out_radius_m=1.0), "keep_out_radius_m"),
        (lambda d: d.update(cell_size_m=-1), "'cell_size_m' must be a finite positive number"),
        (lambda d: d["metric"].pop("position_bounds_m"), "missing field 'metric.position_bounds_m'"),
    ],
)
def test_malformed_world_raises_naming_the_problem(mutate, message):
    data = copy.deepcopy(raw("simple2"))
    mutate(data)
    with pytest.raises(WorldError, match=message):
        world_from_dict(data, "test")


def test_load_from_path(tmp_path):
    p = tmp_path / "mine.json"
    p.write_text(json.dumps(raw("simple")))
    assert load_world(p).name == "simple"
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(WorldError, match="invalid JSON"):
        load_world(bad)
