"""``deepcov inspect``, ``deepcov bench``, the drawing module and the benchmark's numpy reference."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import matplotlib.path
import numpy as np
import pytest
import torch

from deepcov.cli import main
from deepcov.sim import draw, episodes
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def numpy_reference():
    from deepcov.experiments import numpy_world

    return numpy_world


@pytest.fixture(scope="module")
def inspect_882():
    """``deepcov inspect --a 8 --b 8 --c 2 --json`` run once through main()."""
    from contextlib import redirect_stdout
    from io import StringIO

    out = StringIO()
    with redirect_stdout(out):
        assert main(["inspect", "--a", "8", "--b", "8", "--c", "2", "--json"]) == 0
    return json.loads(out.getvalue())


def _run_main(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# --------------------------------------------------------------------------- inspect
def test_inspect_json_keys_types_and_lengths(inspect_882):
    d = inspect_882
    assert list(d) == ["points", "free", "visibility", "coverable", "optimal_steps"]
    assert len(d["points"]) == 11 and all(len(p) == 2 and all(isinstance(v, float) for v in p) for p in d["points"])
    assert len(d["free"]) == 100 and all(isinstance(v, bool) for v in d["free"])
    assert len(d["visibility"]) == 100
    assert all(len(v) == 5 and all(isinstance(b, int) and 0 <= b < 2**11 for b in v) for v in d["visibility"])
    assert isinstance(d["coverable"], int)
    assert len(d["optimal_steps"]) == 100
    assert all(s is None or isinstance(s, int) for s in d["optimal_steps"])


def test_inspect_json_values_for_the_papers_object(inspect_882):
    d = inspect_882
    # world.md §2: p_0 and p_10 at the ends of [b - 3c, b + 3c] = [2, 14], p_5 on the peak (8, 8).
    assert d["points"][0][0] == pytest.approx(2.0) and d["points"][10][0] == pytest.approx(14.0)
    assert d["points"][5] == pytest.approx([8.0, 8.0], abs=1e-6)
    assert sum(d["free"]) == 88  # world.md §9
    assert d["coverable"] == 2047
    steps = d["optimal_steps"]
    assert [s is None for s in steps] == [not f for f in d["free"]]  # null exactly for colliding cells
    free_steps = [s for s in steps if s is not None]
    assert round(sum(free_steps) / len(free_steps), 2) == 5.42
    assert (min(free_steps), max(free_steps)) == (4, 8)
    # Cell 5 (centre (11, 1)) lies under the bell; cell 0 (centre (1, 1)) is left of it.
    assert d["free"][0] and not d["free"][5]


def test_inspect_visibility_bits_agree_with_world_trace(inspect_882):
    world = World(WorldConfig(dtype="float64"))
    points = world.objects(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))["points"]
    for cell, camera in [(54, 2), (42, 2), (21, 0), (5, 3), (77, 4)]:  # (5, 3): a colliding cell
        seen = world.trace(points, world.cell_centres[cell][None], torch.tensor([camera]))[0]
        bits = sum(1 << k for k in range(11) if seen[k])
        assert inspect_882["visibility"][cell][camera] == bits, (cell, camera)
    # By hand: from cell 54, centre (9, 11), looking straight down (camera 2, 0 deg), the middle
    # ray x = 9 meets segment p5-p6 (x from 8 to 9.3) first from above; p5 is 18.4 deg off the
    # axis (inside the 20 deg half-angle) and p6 at 3.8 deg, so both are covered.
    assert inspect_882["visibility"][54][2] >> 5 & 1 and inspect_882["visibility"][54][2] >> 6 & 1
    # The far side is occluded: from cell 21 (centre (3, 5)) facing +x (camera 0, -85 deg) the
    # right flank p7, p8 lies inside the FOV behind the left flank.
    from deepcov.sim import geometry

    theta = torch.deg2rad(torch.tensor([-85.0], dtype=torch.float64))
    inside = geometry.in_fov(points, world.cell_centres[21][None], theta, 40.0, 10.0)[0]
    assert inside[7] and inside[8]
    assert not inspect_882["visibility"][21][0] >> 7 & 1 and not inspect_882["visibility"][21][0] >> 8 & 1


@pytest.mark.slow
def test_inspect_writes_png_and_summary(tmp_path, capsys):
    out = tmp_path / "scene.png"
    code, stdout, err = _run_main(capsys, ["inspect", "--a", "8", "--b", "8", "--c", "2", "--out", str(out)])
    assert code == 0 and err == ""
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "free cells: 88 of 100" in stdout and "mean 5.42" in stdout
    # The default view: the free cell and camera covering the most points.
    assert "view: cell 42 " in stdout
    out2 = tmp_path / "view.png"
    code, stdout, _ = _run_main(
        capsys, ["inspect", "--a", "8", "--b", "8", "--c", "2", "--out", str(out2), "--cell", "54", "--camera", "2"]
    )
    assert code == 0 and out2.stat().st_size > 0 and "view: cell 54 " in stdout and "p5, p6" in stdout


def test_inspect_default_view_choice():
    from deepcov.worlds.plane_inspect import choose_view, make_world

    world = make_world(8.0, 8.0, 2.0)
    cell, camera = choose_view(world, None, None)
    counts = world.fixed_table[0].sum(-1)[world.fixed_objects["free"][0]]
    assert int(world.fixed_table[0, cell, camera].sum()) == int(counts.max())
    assert choose_view(world, 54, None)[0] == 54 and choose_view(world, None, 4)[1] == 4
    assert choose_view(world, 5, 1) == (5, 1)  # a colliding cell can still be drawn when asked for


def test_inspect_uncoverable_points_warn_one_line(capsys):
    # A flat, narrow object at the left wall: p9 cannot be covered from any cell centre.
    code, stdout, err = _run_main(capsys, ["inspect", "--a", "0.5", "--b", "0.5", "--c", "0.5", "--json"])
    assert code == 0
    assert len(err.strip().splitlines()) == 1 and "[9]" in err and "warning" in err
    d = json.loads(stdout)
    assert d["coverable"] == 2047 & ~(1 << 9)
    assert all(s is not None for s in d["optimal_steps"])  # every cell free; the targets leave p9 out


def test_inspect_continuous_kinematics_has_null_optimum(capsys):
    code, stdout, err = _run_main(
        capsys, ["inspect", "--a", "8", "--b", "8", "--c", "2", "--json", "--kinematics", "continuous"]
    )
    assert code == 0 and len(err.strip().splitlines()) == 1
    d = json.loads(stdout)
    assert d["optimal_steps"] == [None] * 100 and sum(d["free"]) == 88


BAD_INSPECT = [
    ["--a", "nan", "--b", "8", "--c", "2"],
    ["--a", "inf", "--b", "8", "--c", "2"],
    ["--a", "0", "--b", "8", "--c", "2"],
    ["--a", "-1", "--b", "8", "--c", "2"],
    ["--a", "8", "--b", "8", "--c", "0"],
    ["--a", "8", "--b", "8", "--c", "-2"],
    ["--a", "8", "--b", "8", "--c", "nan"],
    ["--a", "8", "--b", "nan", "--c", "2"],
    ["--a", "8", "--b", "30", "--c", "2"],  # x-range [24, 36] misses [0, 20]
    ["--a", "8", "--b", "-7", "--c", "2"],  # x-range [-13, -1]
    ["--a", "8", "--b", "8"],  # missing --c
    ["--b", "8", "--c", "2"],  # missing --a
    ["--a", "eight", "--b", "8", "--c", "2"],
    ["--a", "8", "--b", "8", "--c", "2", "--d", "1"],  # unknown flag
    ["--a", "8", "--b", "8", "--c", "2", "--cell", "100"],
    ["--a", "8", "--b", "8", "--c", "2", "--cell", "-1"],
    ["--a", "8", "--b", "8", "--c", "2", "--camera", "5"],
    ["--a", "8", "--b", "8", "--c", "2", "--camera", "-1"],
    ["--a", "8", "--b", "8", "--c", "2", "--kinematics", "teleport"],
]


@pytest.mark.parametrize("args", BAD_INSPECT, ids=[" ".join(a) for a in BAD_INSPECT])
def test_inspect_bad_input_exits_2_with_one_line(capsys, args):
    code, stdout, err = _run_main(capsys, ["inspect", *args])
    assert code == 2 and stdout == ""
    assert len(err.splitlines()) == 1 and err.startswith("deepcov: error: ") and "Traceback" not in err


def test_inspect_bad_output_path_exits_2(tmp_path, capsys):
    code, _, err = _run_main(
        capsys, ["inspect", "--a", "8", "--b", "8", "--c", "2", "--out", str(tmp_path / "missing" / "x.png")]
    )
    assert code == 2 and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "args",
    [
        ["inspect", "--a", "nan", "--b", "8", "--c", "2"],  # a ValueError
        ["compare", "--shapes", "2", "--sweep", ".", "--dqn", "x.pt"],  # a UsageError raised inside a command
    ],
)
@pytest.mark.slow
def test_console_script_bad_input_has_no_traceback(args):
    """``python -m deepcov.cli`` end to end: one stderr line, status 2."""
    proc = subprocess.run([sys.executable, "-m", "deepcov.cli", *args], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr and proc.stdout == ""


# --------------------------------------------------------------------------- bench
def test_bench_json_keys(capsys):
    args = ["bench", "--batch-sizes", "1,8", "--steps", "3", "--numpy-steps", "300", "--threads", "1", "--json"]
    code, stdout, _ = _run_main(capsys, args)
    assert code == 0
    d = json.loads(stdout)
    for key in ("env_steps_per_s", "fixed_env_steps_per_s", "fixed_step_only_env_steps_per_s", "speedup_vs_numpy"):
        assert set(d[key]) == {"1", "8"} and all(v > 0 for v in d[key].values())
    assert d["numpy_env_steps_per_s"] > 0
    assert d["speedup_vs_numpy"]["8"] == pytest.approx(d["env_steps_per_s"]["8"] / d["numpy_env_steps_per_s"])
    assert d["device"] == "cpu" and d["threads"] == 1 and d["torch"] == torch.__version__ and d["objects"] == "random"
    assert d["steps"] == {"1": 3, "8": 3} and d["numpy_steps"] == 300


def test_bench_default_steps():
    from deepcov.experiments.bench import default_steps

    assert [default_steps(b) for b in (1, 256, 4096, 65536)] == [500, 500, 256, 20]


def test_bench_fixed_only_and_table(capsys):
    code, stdout, _ = _run_main(capsys, ["bench", "--batch-sizes", "4", "--steps", "2", "--fixed", "--json"])
    d = json.loads(stdout)
    assert code == 0 and d["objects"] == "fixed" and d["env_steps_per_s"] == d["fixed_env_steps_per_s"]
    code, stdout, _ = _run_main(capsys, ["bench", "--batch-sizes", "2", "--steps", "2", "--numpy-steps", "0"])
    assert code == 0 and "random steps/s" in stdout and "n/a" in stdout


BAD_BENCH = [
    ["--batch-sizes", "0"],
    ["--batch-sizes", "1,x"],
    ["--batch-sizes", ""],
    ["--steps", "0"],
    ["--steps", "many"],
    ["--threads", "0"],
    ["--numpy-steps", "-1"],
    ["--device", "tpu"],
    ["--frobnicate"],
]


@pytest.mark.parametrize("args", BAD_BENCH, ids=[" ".join(a) for a in BAD_BENCH])
def test_bench_bad_input_exits_2(capsys, args):
    code, stdout, err = _run_main(capsys, ["bench", *args])
    assert code == 2 and stdout == "" and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_bench_cuda_without_gpu_exits_2(capsys):
    code, _, err = _run_main(capsys, ["bench", "--device", "cuda", "--batch-sizes", "1", "--steps", "1"])
    assert code == 2 and "no CUDA device" in err and len(err.splitlines()) == 1


# --------------------------------------------------------------------------- numpy reference
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_numpy_reference_agrees_with_world(numpy_reference, dtype):
    """Same shapes, starts and actions: same points, free cells, rewards, cells, coverage, termination."""
    world = World(WorldConfig(dtype=dtype), seed=3)
    n, steps = 40, 12
    state = world.reset(batch_size=n)
    rng = np.random.default_rng(0)
    envs = []
    for k in range(n):
        env = numpy_reference.CoverageEnv(rng)
        env.reset(state.shape[k].double().numpy(), int(state.cell[k]))
        np.testing.assert_allclose(
            env.points, state.points[k].double().numpy(), atol=1e-9 if dtype == "float64" else 1e-4
        )
        assert (env.free == state.free[k].numpy()).all()
        envs.append(env)
    gen = torch.Generator().manual_seed(1)
    terminated = 0
    for _ in range(steps):
        action = torch.randint(world.config.n_actions, (n,), generator=gen)
        st = world.step(state, action)
        state = st.state
        for k, env in enumerate(envs):
            reward, term, trunc = env.step(int(action[k]))
            assert reward == pytest.approx(float(st.reward[k]))
            assert env.cell == int(state.cell[k])
            assert (env.covered == state.covered[k].numpy()).all()
            assert term == bool(st.terminated[k]) and trunc == bool(st.truncated[k])
        terminated += int(st.terminated.sum())
    assert state.covered.any(), "the random steps covered something"


def test_numpy_reference_by_hand(numpy_reference):
    env = numpy_reference.CoverageEnv(np.random.default_rng(0))
    env.reset((8.0, 8.0, 2.0), start_cell=54)  # centre (9, 11)
    assert env.free.sum() == 88
    reward, term, trunc = env.step(0 * 5 + 2)  # stay, look straight down: p5 and p6 (see above)
    assert env.covered[5] and env.covered[6] and reward == -1 + 2 * env.covered.sum()
    assert not term and not trunc
    env.step(7 * 5 + 2)  # move 7 heads 270 deg: down to cell 44, centre (9, 9), above f(9) = 7.06
    assert env.cell == 44
    env.reset((8.0, 8.0, 2.0), start_cell=0)  # centre (1, 1)
    reward, _, _ = env.step(5 * 5 + 2)  # heading 180 deg leaves the grid: blocked, no penalty
    assert env.cell == 0 and reward == -1 + 2 * env.covered.sum()
    env.reset((8.0, 8.0, 2.0), start_cell=1)  # centre (3, 1)
    reward, _, _ = env.step(2 * 5 + 2)  # 45 deg to cell 12, centre (5, 3), inside the hull: collision
    assert env.cell == 1 and reward == -1 - 100 + 2 * env.covered.sum()


def test_numpy_reference_steps_per_second(numpy_reference):
    rate = numpy_reference.steps_per_second(n_envs=4, n_steps=200, seed=0)
    assert math.isfinite(rate) and rate > 0


# --------------------------------------------------------------------------- drawing
@pytest.mark.slow
def test_episode_and_sensor_figures(tmp_path):
    from deepcov.sim import oracle

    world = World(WorldConfig(dtype="float64"))
    shape = (10.0, 10.0, 2.5)  # the paper's Fig. 6a object
    plan = oracle.optimal_plan(world, shape, 0)
    episode = episodes.record_episode(world, shape, 0, actions=plan)
    assert episode.positions.shape == (len(plan) + 1, 2) and episode.seen.shape == (len(plan), 11)
    first = episode.first_covered
    assert (first > 0).all() and first.max() == len(plan)  # the optimal plan's last step covers something new
    for k, t in enumerate(first):
        assert episode.seen[t - 1, k] and not episode.seen[: t - 1, k].any()
    fig = draw.episode_figure(world, episode)
    fig.savefig(tmp_path / "episode.png")
    cell, camera = draw.occluding_view(world, (8.0, 8.0, 2.0))
    assert world.fixed is False and 0 <= cell < 100 and 0 <= camera < 5
    draw.sensor_figure(world).savefig(tmp_path / "sensor.png")
    assert (tmp_path / "episode.png").stat().st_size > 0 and (tmp_path / "sensor.png").stat().st_size > 0


def test_ray_hits_match_the_tracer():
    """The drawing's ray hits (the tracer's own algebra) see the same points as the world (ignoring the FOV test)."""
    world = World(WorldConfig(dtype="float64"))
    points = world.objects(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))["points"][0]
    c = world.config
    for cell, camera in [(54, 2), (21, 0), (42, 2)]:
        deg = c.cameras_deg[camera]
        hits, seen = draw.ray_hits(world, points, world.cell_centres[cell], deg)
        segs = seen.any(0)
        visible = segs | np.roll(segs, 1)
        from deepcov.sim import geometry

        theta = torch.deg2rad(torch.tensor([deg], dtype=torch.float64))
        inside = geometry.in_fov(points[None], world.cell_centres[cell][None], theta, c.fov_deg, c.range_m)[0]
        covered = world.trace(points[None], world.cell_centres[cell][None], torch.tensor([camera]))[0]
        assert ((visible & inside.numpy()) == covered.numpy()).all(), (cell, camera)
        assert np.isfinite(hits).all(axis=1).sum() >= 1


def test_drawn_hits_lie_on_their_rays_and_the_hull_ring_is_the_worlds():
    from deepcov.sim import geometry

    world = World(WorldConfig(dtype="float64"))
    obj = world.objects(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))
    points, position = obj["points"][0], world.cell_centres[54]
    rho = draw.ray_origins(world, position, 0.0)
    hits, _ = draw.ray_hits(world, points, position, 0.0)
    x = position.numpy()
    for origin, hit in zip(rho, hits, strict=True):
        if np.isfinite(hit).all():  # on the segment from rho_i to the sensor
            d, e = x - origin, hit - origin
            assert abs(d[0] * e[1] - d[1] * e[0]) < 1e-9 and 0 <= e @ d <= d @ d + 1e-9
    ring = draw.hull_ring(points)
    centres = world.cell_centres
    inside = matplotlib.path.Path(ring).contains_points(centres.numpy())
    hull = geometry.collides(centres[None], obj["normals"], obj["offsets"])[0].numpy()
    assert (inside == hull).all()  # the drawn ring holds exactly the colliding cell centres
