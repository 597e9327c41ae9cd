"""Generated worlds: reproducible, feasible, connected, and loaded like shipped ones."""

import json

import numpy as np
import pytest

from jaxtraj.cli import main
from jaxtraj.planning import plan
from jaxtraj.worlds import FAMILIES, generate_world, load_world, parse_seeds, suite_worlds, world_from_dict, write_world
from jaxtraj.worlds.boxes import clearance


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_same_seed_same_bytes_other_seed_other_world(family):
    a, b = generate_world(family, seed=3), generate_world(family, seed=3)
    assert json.dumps(a) == json.dumps(b)
    c = generate_world(family, seed=4)
    assert c["grid"] != a["grid"] or c["start"] != a["start"]


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_endpoints_feasible_apart_and_connected(family, seed):
    content = generate_world(family, seed=seed)
    world = world_from_dict(content)
    assert world.dimension == FAMILIES[family].dimension
    assert len(world.obstacle_cells) == content["n_obstacles"] == int((world.grid == 1).sum())
    ends = np.array([world.start, world.goal])
    if world.boxes is None:
        world.check_endpoints()  # raises inside a keep-out zone
        assert world.nearest_obstacle(ends)[0].min() >= world.keep_out_radius
    else:  # 3D: the UAV's radius from every box, nothing relaxed
        assert clearance(world.boxes, ends)[0].min() >= 0.0
        assert not world.boxes.relaxed.any() and world.endpoint_notes() == []
    apart = np.linalg.norm(world.goal_cell - world.start_cell)
    assert apart >= 0.5 * np.linalg.norm(world.grid.shape)
    path = plan(world, "lazy-theta", clearance=True)
    assert path.min_clearance_m >= -1e-9 or world.dimension == 3
    # the stored Lazy Theta* path is the pipeline's own (default neighbourhood, no clearance)
    assert np.array_equal(world.lazy_theta_path_cells, plan(world, "lazy-theta").waypoints_cells)


def test_columns_density_and_metric_frame():
    content = generate_world("columns", seed=2, size=12, density=0.2)
    world = world_from_dict(content)
    assert world.grid.shape == (12, 12)
    assert len(world.obstacle_cells) == round(0.2 * 144)
    assert world.cell_size == pytest.approx(4.0 / 12)
    assert world.obstacle_radius == pytest.approx(world.cell_size * np.sqrt(2) / 2)
    np.testing.assert_allclose(world.start, [*(world.start_cell * world.cell_size - 2.0), 1.0])


def test_maze_without_knock_outs_is_a_perfect_maze():
    """Density 0: the free cells form a spanning tree (connected, one fewer adjacency than cells)
    inside an unbroken outer wall."""
    world = world_from_dict(generate_world("maze", seed=5, size=11, density=0.0))
    free = world.grid == 0
    assert not free[0].any() and not free[-1].any() and not free[:, 0].any() and not free[:, -1].any()
    edges = int((free[1:] & free[:-1]).sum() + (free[:, 1:] & free[:, :-1]).sum())
    assert edges == int(free.sum()) - 1
    more = world_from_dict(generate_world("maze", seed=5, size=11, density=0.5))
    assert (more.grid == 0).sum() > free.sum()  # knocked-out walls add loops


def test_written_world_loads_like_a_shipped_one(tmp_path):
    content = generate_world("spheres", seed=1)
    path = write_world(content, tmp_path / "w.json")
    world = load_world(path)
    assert world.name == content["name"] == "spheres-10-0.15-s1"
    assert world.grid.shape == (10, 10, 5) and world.boxes is not None
    np.testing.assert_array_equal(world.obstacle_cells, np.unique(content["obstacles"], axis=0))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"family": "hills", "seed": 0}, "unknown world family 'hills'"),
        ({"family": "columns", "seed": -1}, "seed must be a non-negative integer"),
        ({"family": "columns", "seed": True}, "seed must be a non-negative integer"),
        ({"family": "columns", "seed": 0, "size": 3}, "columns size must be an integer in [4, 64]"),
        ({"family": "maze", "seed": 0, "size": 10}, "maze size must be odd"),
        ({"family": "spheres", "seed": 0, "density": 0.9}, "spheres density must be in [0, 0.4]"),
        ({"family": "columns", "seed": 0, "density": float("nan")}, "columns density must be in"),
        ({"family": "columns", "seed": 0, "size": 20, "density": 0.5}, "no feasible, connected start and goal"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError) as info:
        generate_world(kwargs.pop("family"), **kwargs)
    assert message in str(info.value)


def test_seeds_and_suites():
    assert parse_seeds("0:3") == range(3)
    assert parse_seeds("5") == range(5, 6)
    for bad in ("3:1", "a", "-1:2", "1:x", ""):
        with pytest.raises(ValueError, match="seeds must be"):
            parse_seeds(bad)
    worlds = suite_worlds("dense-columns", range(2))
    assert list(worlds) == ["columns-10-0.35-s0", "columns-10-0.35-s1"]
    with pytest.raises(ValueError, match="unknown suite 'x'"):
        suite_worlds("x", range(1))


def test_cli_generates_files_and_answers_bad_input(tmp_path, capsys):
    assert main(["worlds", "generate", "--family", "columns", "--seeds", "0:2", "--out", str(tmp_path / "d")]) == 0
    files = sorted(p.name for p in (tmp_path / "d").iterdir())
    assert files == ["columns-10-0.25-s0.json", "columns-10-0.25-s1.json"]
    assert json.loads((tmp_path / "d" / files[0]).read_text()) == generate_world("columns", seed=0)
    assert main(["worlds", "generate", "--family", "maze", "--out", str(tmp_path / "m.json")]) == 0
    assert load_world(tmp_path / "m.json").name == "maze-9-0.2-s0"
    capsys.readouterr()
    for argv, message in [
        (["--family", "lava", "--out", "x.json"], "unknown world family 'lava'"),
        (["--family", "columns", "--seeds", "0:3", "--out", str(tmp_path / "x.json")], "need a directory"),
        (["--family", "columns", "--density", "0.8", "--out", "x.json"], "density must be in [0, 0.5]"),
    ]:
        assert main(["worlds", "generate", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
