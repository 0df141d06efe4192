"""Objects beyond the bell: points validation, the arc-length rule, the families, and the world,
tracer, oracle and environments on point objects (against the scalar reference where it applies)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scalar_reference as ref
import torch

from deepcov.learners import validate_run_config
from deepcov.sim import objects, oracle
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World
from deepcov.util.settings import ConfigError

# Hand-built objects of 11 points: a box, an L-shaped step and an overhanging (inverted) trapezoid.
BOX = [[4, 0], [4, 3], [4, 6], [4, 9], [6, 9], [8, 9], [10, 9], [10, 6], [10, 3], [10, 1.5], [10, 0]]
STEP = [[3, 0], [3, 4], [3, 8], [5, 8], [7, 8], [7, 6], [7, 4], [10, 4], [13, 4], [13, 2], [13, 0]]
OVERHANG = [[8, 0], [7, 2], [6, 4], [5, 6], [8, 6], [11, 6], [14, 6], [15, 6], [14, 4], [13, 2], [12, 0]]
HAND_BUILT = {"box": BOX, "step": STEP, "overhang": OVERHANG}


def cells() -> torch.Tensor:
    return World(WorldConfig(dtype="float64")).cell_centres


# --------------------------------------------------------------------------- validation
def test_hand_built_objects_and_bells_are_valid():
    for pts in HAND_BUILT.values():
        assert objects.check_points(pts, cells=cells()).shape == (11, 2)
    bell = World(WorldConfig(dtype="float64")).objects(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))
    objects.check_points(bell["points"][0], cells=cells())


def _with(k: int, point) -> list:
    pts = [list(p) for p in BOX]
    pts[k] = point
    return pts


@pytest.mark.parametrize(
    "points, message",
    [
        (BOX[:10], r"11 \[x, y\] pairs, got an array of shape \(10, 2\)"),
        ([[1, 2, 3]] * 11, r"11 \[x, y\] pairs, got an array of shape \(11, 3\)"),
        ([["a", 1]] * 11, r"\[x, y\] pairs of numbers"),
        (_with(4, [float("nan"), 9]), r"point 4 \(nan, 9\) is not finite"),
        (_with(2, [4, float("inf")]), r"point 2 \(4, inf\) is not finite"),
        (_with(0, [4, -0.5]), r"point 0 \(4, -0.5\) lies below the ground y = 0"),
        (_with(5, [8, 21]), r"point 5 \(8, 21\) lies outside the workspace \[0, 20\] x \[0, 20\]"),
        (_with(10, [20.5, 0]), r"point 10 \(20.5, 0\) lies outside the workspace"),
        (_with(4, [4, 9]), r"points 3 and 4 coincide"),
        (_with(9, [2, 1.5]), r"not simple: segment 0 \(p0-p1\) meets segment 8 \(p8-p9\)"),  # crosses the wall
        (_with(1, [4, 8]), r"not simple: segment 0 \(p0-p1\) meets segment 1 \(p1-p2\)"),  # folds back at p1
        ([[1 + k, 1.0] for k in range(11)], r"not simple"),  # all on one line: folds back at the closing chord
        ([[0, 0], [0, 20], [20, 20], [20, 0]] + [[20 - 2 * k, 0] for k in range(1, 8)], r"no start cell is free"),
    ],
)
def test_bad_points_are_refused_with_one_line(points, message):
    with pytest.raises(ValueError, match=message) as err:
        objects.check_points(points, cells=cells())
    assert "\n" not in str(err.value)


def test_a_bow_tie_is_not_simple():
    # The top crosses itself: p4 -> p5 goes right while p5 -> p6 comes back across p3 -> p4.
    pts = [[4, 0], [4, 3], [4, 6], [4, 9], [9, 12], [9, 6], [5, 12], [10, 6], [10, 3], [10, 1.5], [10, 0]]
    with pytest.raises(ValueError, match="not simple: segment 3"):
        objects.check_points(pts)
    assert not bool(objects.valid_points(torch.tensor([pts], dtype=torch.float64), 20.0)[0])


# --------------------------------------------------------------------------- arc length, families
def test_resample_is_uniform_in_arc_length_along_a_polyline():
    outline = torch.tensor([[[0.0, 0.0], [0.0, 3.0], [4.0, 3.0], [4.0, 0.0]]], dtype=torch.float64)  # length 10
    pts = objects.resample(outline, 11)[0]
    expected = [[0, 0], [0, 1], [0, 2], [0, 3], [1, 3], [2, 3], [3, 3], [4, 3], [4, 2], [4, 1], [4, 0]]
    torch.testing.assert_close(pts, torch.tensor(expected, dtype=torch.float64))


def test_resample_of_a_dense_bell_is_the_spec_rule():
    a, b, c = 8.0, 8.0, 2.0
    x = np.linspace(b - 3 * c, b + 3 * c, 2001)
    outline = torch.tensor(np.stack([x, ref.bell(a, b, c, x)], -1))[None]
    np.testing.assert_allclose(objects.resample(outline, 11)[0].numpy(), ref.boundary_points(a, b, c), atol=1e-9)


@pytest.mark.parametrize("name", list(objects.FAMILIES))
def test_every_family_draws_valid_objects_reproducibly(name):
    config = WorldConfig(families={name: 1.0}, dtype="float64")
    state = World(config, seed=3).reset(batch_size=64)
    valid = objects.valid_points(state.points, config.workspace, cells())
    # About 2 % of the paper's bells, cut by the workspace edge, have a base chord crossing a low tail:
    # the world takes them as world.md §2 defines them; every other family draws only valid objects.
    assert bool(valid.all()) if name != "bell" else valid.double().mean() > 0.9
    assert bool(state.free.gather(1, state.cell[:, None]).all())  # starts are free
    again = World(config, seed=3).reset(batch_size=64)
    assert torch.equal(state.points, again.points) and torch.equal(state.cell, again.cell)
    lo, hi = World(config).shape_low, World(config).shape_high
    assert bool(((state.shape >= lo) & (state.shape <= hi)).all())  # observations stay in bounds


@pytest.mark.slow
def test_the_mix_follows_the_weights():
    config = WorldConfig(families={"box": 3.0, "dome": 1.0, "star": 0.0})
    shape, points, family = objects.draw(config, 4000, torch.Generator().manual_seed(0), torch.float64, "cpu", cells())
    names = list(objects.FAMILIES)
    share = (family == names.index("box")).double().mean().item()
    assert abs(share - 0.75) < 0.03
    assert set(family.tolist()) == {names.index("box"), names.index("dome")}
    box = points[family == names.index("box")]
    assert bool((box[:, 0, 1] == 0).all() & (box[:, -1, 1] == 0).all())  # boxes stand on the ground


def test_bell_family_keeps_the_bells_parameters():
    world = World(WorldConfig(families={"bell": 1.0, "box": 1.0}, dtype="float64"), seed=0)
    state = world.reset(batch_size=200)
    bells = World(WorldConfig(dtype="float64")).objects(state.shape)["points"]
    is_bell = (bells - state.points).abs().amax(dim=(1, 2)) < 1e-12
    assert 60 < int(is_bell.sum()) < 140  # about half are bells, drawn from their (a, b, c)


@pytest.mark.parametrize(
    "families, message",
    [({"cube": 1.0}, "unknown family 'cube'"), ({"box": -1.0}, "non-negative"), ({"box": 0.0}, "positive sum")],
)
def test_bad_family_mix_is_refused(families, message):
    with pytest.raises(ConfigError, match=message):
        validate_run_config({"learner": "tabular", "world": {"families": families}})


def test_fixed_points_config_is_validated():
    with pytest.raises(ConfigError, match=r"world.points: points\[0\]: points 3 and 4 coincide|coincide"):
        validate_run_config({"learner": "tabular", "world": {"points": [_with(4, [4, 9])]}})
    with pytest.raises(ConfigError, match="exclusive"):
        validate_run_config({"learner": "tabular", "world": {"points": [BOX], "shapes": [[8, 8, 2]]}})


# --------------------------------------------------------------------------- world and tracer
@pytest.mark.parametrize("name", list(HAND_BUILT))
def test_free_cells_and_tracer_match_the_scalar_reference(name):
    pts = np.array(HAND_BUILT[name], dtype=float)
    world = World(WorldConfig(points=[HAND_BUILT[name]], dtype="float64"), seed=0)
    free = world.fixed_objects["free"][0].tolist()
    assert free == [not ref.collides(pts, ref.cell_centre(c)) for c in range(100)]
    table = world.fixed_table[0]  # [C, K, P], traced by the batched tracer
    for cell in range(100):
        for cam in range(5):
            got = sum(1 << k for k in range(11) if table[cell, cam, k])
            assert got == ref.covered_mask(pts, ref.cell_centre(cell), cam), (cell, cam)


def test_hull_of_collinear_points_keeps_every_side():
    """The box's sides hold 4, 4 and 5 collinear points: its hull is still the 4 sides."""
    for dtype in (torch.float32, torch.float64):
        from deepcov.sim import geometry

        normals, offsets = geometry.hull_halfplanes(torch.tensor([BOX], dtype=dtype), merge=True)
        edges = normals.norm(dim=-1) > 0
        assert int(edges.sum()) == 4
        got = sorted((tuple(n.round().tolist()), float(o)) for n, o in zip(normals[edges], offsets[edges], strict=True))
        assert got == [((-1.0, 0.0), -4.0), ((0.0, -1.0), 0.0), ((0.0, 1.0), 9.0), ((1.0, 0.0), 10.0)]


@pytest.mark.parametrize("name", [k for k in objects.FAMILIES if k != "bell"])
def test_float32_hulls_of_family_objects_agree_with_float64(name):
    """Rounding must not drop a hull edge: free cells agree wherever a cell is not within 1 mm of the hull."""
    world64 = World(WorldConfig(families={name: 1.0}, dtype="float64"), seed=5)
    state = world64.reset(batch_size=128)
    world32 = World(WorldConfig(dtype="float32"))
    free32 = world32.objects(state.points.float())["free"]
    excess = torch.einsum("bhk,ck->bch", state.normals, world64.cell_centres) - state.offsets[:, None]
    margin = excess.amax(-1).abs()  # [B, C] metres from the float64 hull's boundary (outside: distance)
    clear = margin > 1e-3
    assert torch.equal(free32[clear], state.free[clear])


def test_point_object_episode_matches_reference_step_by_step():
    pts = np.array(STEP, dtype=float)
    world = World(WorldConfig(dtype="float64"), seed=0)
    state = world.reset(shapes=torch.tensor([STEP], dtype=torch.float64), start_cell=torch.tensor([0]))
    assert state.targets.all() and torch.equal(state.points[0], torch.tensor(STEP, dtype=torch.float64))
    position, covered = tuple(state.position[0].tolist()), 0
    rng = np.random.default_rng(0)
    for _ in range(30):
        move, cam = int(rng.integers(9)), int(rng.integers(5))
        expected = ref.step(pts, position, covered, move, cam)
        out = world.step(state, torch.tensor([move * 5 + cam]))
        state = out.state
        assert tuple(state.position[0].tolist()) == pytest.approx(expected.position)
        assert sum(1 << k for k in range(11) if state.covered[0, k]) == expected.covered
        assert out.reward.item() == expected.reward and bool(out.collided[0]) == expected.collided
        position, covered = expected.position, expected.covered


def test_fixed_point_world_matches_given_objects_and_refuses_others():
    world = World(WorldConfig(points=[BOX, STEP]), seed=0)
    state = world.reset(batch_size=50)
    assert set(state.object_id.tolist()) == {0, 1}
    given = world.reset(shapes=torch.tensor([STEP]), start_cell=torch.tensor([0]))
    assert given.object_id.tolist() == [1]
    with pytest.raises(ValueError, match="not one of the fixed objects"):
        world.reset(shapes=torch.tensor([OVERHANG]), start_cell=torch.tensor([0]))
    with pytest.raises(ValueError, match="not one of the fixed objects"):
        world.reset(shapes=torch.tensor([[8.0, 8.0, 2.0]]), start_cell=torch.tensor([0]))


# --------------------------------------------------------------------------- oracle
@pytest.mark.slow
@pytest.mark.parametrize("name", ["box", "overhang"])
def test_oracle_on_a_point_object_matches_search_and_replays(name):
    from test_oracle import Reference

    world = World(WorldConfig(dtype="float64"))
    reference = Reference(world, HAND_BUILT[name])
    steps = oracle.optimal_steps(world, torch.tensor([HAND_BUILT[name]]))[0]
    for cell in [c for c in range(100) if reference.free[c]][::9]:
        assert int(steps[cell]) == reference.forward(cell, 0), cell
        plan = oracle.optimal_plan(world, HAND_BUILT[name], cell)
        state = world.reset(shapes=torch.tensor([HAND_BUILT[name]]), start_cell=torch.tensor([cell]))
        for action in plan:
            out = world.step(state, torch.tensor([action]))
            state = out.state
        assert len(plan) == int(steps[cell]) and bool(out.terminated[0])


# --------------------------------------------------------------------------- environments, cases, CLI
def test_gym_envs_reset_with_points():
    from deepcov.envs.gym_env import CoverageEnv
    from deepcov.envs.gym_vector import CoverageVectorEnv

    env = CoverageEnv()
    obs, info = env.reset(options={"points": BOX, "start_cell": 0})
    assert info["points"].tolist() == [[float(x), float(y)] for x, y in BOX] and info["cell"] == 0
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match=r"reset option points: point 0 \(4, -0.5\) lies below the ground"):
        env.reset(options={"points": _with(0, [4, -0.5])})
    with pytest.raises(ValueError, match="exclusive"):
        env.reset(options={"points": BOX, "shape": (8, 8, 2)})
    vec = CoverageVectorEnv(2)
    _, vinfo = vec.reset(options={"points": [BOX, STEP], "start_cell": [0, 99]})
    assert vinfo["points"][1].tolist() == [[float(x), float(y)] for x, y in STEP]


def test_torchrl_env_resets_with_points():
    from tensordict import TensorDict

    from deepcov.envs.torchrl_env import CoverageTorchRLEnv

    env = CoverageTorchRLEnv(World(WorldConfig(families={"box": 1.0, "star": 1.0}), seed=0), 2)
    env.reset()
    given = torch.tensor([BOX, STEP], dtype=torch.float32)
    env.reset(TensorDict(points=given, start_cell=torch.tensor([0, 99]), batch_size=[2]))
    assert torch.equal(env.state.points, given) and env.state.cell.tolist() == [0, 99]
    with pytest.raises(ValueError, match="not simple"):
        env.reset(TensorDict(points=torch.tensor([BOX, [[1 + k, 1.0] for k in range(11)]]), batch_size=[2]))


def test_cases_files_take_points(tmp_path):
    from deepcov.eval.scoring import evaluation_world
    from deepcov.sim.cases import parse_cases, read_cases

    path = tmp_path / "cases.json"
    path.write_text(json.dumps([{"points": BOX, "start_cell": 0}, {"points": STEP, "start_cell": 99}]))
    shapes, cells_ = parse_cases(path)
    assert shapes.shape == (2, 11, 2) and cells_.tolist() == [0, 99]
    cases = read_cases(path, evaluation_world(WorldConfig()))
    assert torch.equal(cases.objects, shapes) and cases.coverable.all()
    path.write_text(json.dumps([{"points": BOX, "start_cell": 0}, {"a": 8, "b": 8, "c": 2, "start_cell": 0}]))
    with pytest.raises(ValueError, match="mixes points and"):
        parse_cases(path)
    path.write_text(json.dumps([{"points": BOX, "start_cell": 2}]))
    with pytest.raises(ValueError, match="case 0: start_cell 2 collides"):
        read_cases(path, evaluation_world(WorldConfig()))
    path.write_text(json.dumps([{"points": _with(3, [4, 25]), "start_cell": 0}]))
    with pytest.raises(ValueError, match=r"case 0: point 3 \(4, 25\) lies outside"):
        read_cases(path, evaluation_world(WorldConfig()))


@pytest.mark.slow
def test_inspect_points_json_is_the_bells_format(tmp_path, capsys):
    from deepcov.cli import main

    assert main(["inspect", "--a", "8", "--b", "8", "--c", "2", "--json"]) == 0
    bell = json.loads(capsys.readouterr().out)
    path = tmp_path / "box.json"
    path.write_text(json.dumps({"points": BOX}))
    assert main(["inspect", "--points", str(path), "--json", "--out", str(tmp_path / "box.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(bell) and (tmp_path / "box.png").stat().st_size > 0
    assert out["points"] == [[float(x), float(y)] for x, y in BOX]
    assert sum(out["free"]) == 85 and out["coverable"] == 2047
    assert min(s for s in out["optimal_steps"] if s is not None) >= 1
    path.write_text(json.dumps({"points": _with(4, [4, 9])}))
    assert main(["inspect", "--points", str(path)]) == 2
    assert capsys.readouterr().err.strip().endswith("points 3 and 4 coincide")
    assert main(["inspect", "--points", str(path), "--a", "8"]) == 2


# --------------------------------------------------------------------------- the learner on any object
def test_after_points_observation_is_after_without_the_shape():
    from deepcov.sim.observations import get_builder, plain_size

    world = World(WorldConfig(families={"box": 1.0, "blob": 1.0}), seed=0)
    state = world.reset(batch_size=6)
    after, points = get_builder("after")(world, state), get_builder("after_points")(world, state)
    plain = plain_size(world.config)
    assert torch.equal(points, torch.cat([after[:, : plain - 3], after[:, plain:]], 1))
    layout = get_builder("after_points").layout(world)
    assert int(layout["act"].max()) < points.shape[1] and int(layout["glob"].max()) < points.shape[1]
    torch.testing.assert_close(points[:, layout["rel"]], after[:, get_builder("after").layout(world)["rel"]])


@pytest.mark.slow
def test_dqn_trains_on_a_family_mix_and_evaluates_point_cases(tmp_path, capsys):
    from deepcov.cli import main
    from deepcov.learners import dqn
    from deepcov.runs.rundir import RunDir

    config = validate_run_config(
        {
            "learner": "dqn",
            "seed": 1,
            "world": {"families": {"box": 1.0, "star": 1.0, "bell": 1.0}, "max_steps": 30},
            "settings": {
                "env": {"observation": "after_points", "num_envs": 8},
                "collector": {"total_frames": 512, "frames_per_batch": 64, "init_random_frames": 128},
                "buffer": {"buffer_size": 1024, "batch_size": 32},
                "model": {"network": "action_in", "hidden": [32], "head": 16},
                "logger": {
                    "val_every_frames": 512,
                    "val_cases": 8,
                    "figure_every_frames": 512,
                    "checkpoint_every_frames": 512,
                    "log_every_frames": 256,
                },
            },
        }
    )
    run = RunDir(tmp_path / "run")
    dqn.train(config, run)
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps([{"points": OVERHANG, "start_cell": c} for c in (0, 9, 99)]))
    capsys.readouterr()  # the training's own output
    assert main(["evaluate", "--checkpoint", str(run.final_checkpoint), "--cases", str(cases), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["results"]) == 3 and out["summary"]["learner"] == "dqn"


def test_objects_config_file_validates():
    from deepcov.learners import load_run_config

    config = load_run_config("configs/dqn_objects.yaml")
    assert set(config.world.families) == set(objects.FAMILIES) and config.settings.env.observation == "after_points"


@pytest.mark.slow
def test_render_draws_point_objects_and_the_families(tmp_path, capsys):
    from deepcov.cli import main

    path = tmp_path / "step.json"
    path.write_text(json.dumps({"points": STEP}))
    out = tmp_path / "episode.png"
    assert main(["render", "--optimal", "--points", str(path), "--start-cell", "0", "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    assert main(["render", "--families", "--out", str(tmp_path / "families.png")]) == 0
    assert (tmp_path / "families.png").stat().st_size > 0
    assert main(["render", "--optimal", "--points", str(path), "--a", "8", "--start-cell", "0", "--out", str(out)]) == 2
    assert "instead of" in capsys.readouterr().err


def test_evaluate_all_starts_of_a_points_file(tmp_path, capsys):
    from deepcov.cli import main

    path = tmp_path / "box.json"
    path.write_text(json.dumps({"points": BOX}))
    ckpt = "checkpoints/tabular_random.pt"
    assert main(["evaluate", "--checkpoint", ckpt, "--points", str(path), "--all-starts", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["results"]) == 85  # the box's free cells


@pytest.mark.slow
def test_gif_and_gym_frames_draw_the_point_object(tmp_path):
    from deepcov.cli import main
    from deepcov.envs.gym_env import CoverageEnv

    path = tmp_path / "step.json"
    path.write_text(json.dumps({"points": STEP}))
    out = tmp_path / "episode.gif"
    assert main(["render", "--optimal", "--points", str(path), "--start-cell", "0", "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    env = CoverageEnv(render_mode="rgb_array")
    env.reset(options={"points": BOX, "start_cell": 0})
    frame = env.render()
    env.reset(options={"shape": (2.0, 15.0, 1.0), "start_cell": 0})  # another object, away from the box
    assert frame.shape == (480, 480, 3) and not np.array_equal(frame, env.render())
