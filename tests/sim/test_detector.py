"""The noisy detector: its curve, per-view rates, look-alikes, clutter, positions, and that the
noise is a function of (episode seed, pose) shared by the env and the batched function."""

import numpy as np
import pytest

from loat_graph.scenes import Pose
from loat_graph.sim.detector import (
    PROB_SCALE,
    DetectionTable,
    NoiseModel,
    detection_probability,
    detection_table,
    instance_probabilities,
    noisy_detections,
    uniforms,
)
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world, make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]
SEEDS = np.arange(4000)


def test_curve_matches_the_documented_formula_and_falls():
    n = NoiseModel(recall=0.9, half_size_deg=4.0, size_slope=3.0, distance_drop=0.3)
    # At the half size and distance 0: recall / 2; at max distance 0.7 of that.
    assert detection_probability(0.0, 4.0, n, 1.5) == pytest.approx(0.45)
    assert detection_probability(1.5, 4.0, n, 1.5) == pytest.approx(0.45 * 0.7)
    # theta = 8 deg: size factor 8^3 / (8^3 + 4^3) = 8 / 9.
    assert detection_probability(0.75, 8.0, n, 1.5) == pytest.approx(0.9 * 8 / 9 * 0.85)
    d = np.linspace(0, 1.5, 7)
    assert (np.diff(detection_probability(d, 5.0, n, 1.5)) < 0).all()
    s = np.array([1.0, 2.0, 4.0, 8.0, 30.0])
    assert (np.diff(detection_probability(0.5, s, n, 1.5)) > 0).all()
    assert detection_probability(0.0, 1e4, n, 1.5) == pytest.approx(0.9)


def test_uniforms_are_a_deterministic_hash():
    a = uniforms(np.array([1, 1, 2]), np.array([5, 6, 5]), 1, 4)
    assert a.shape == (3, 4) and (a >= 0).all() and (a < 1).all()
    np.testing.assert_array_equal(a, uniforms(np.array([1, 1, 2]), np.array([5, 6, 5]), 1, 4))
    assert len({tuple(r) for r in a}) == 3  # seed and pose both change the draws
    assert not np.array_equal(a, uniforms(np.array([1, 1, 2]), np.array([5, 6, 5]), 2, 4))
    big = uniforms(np.zeros(20000, np.int64), np.arange(20000), 1, 1)
    assert abs(big.mean() - 0.5) < 0.01 and abs((big < 0.1).mean() - 0.1) < 0.006


@pytest.fixture
def mug_world(tmp_cache):
    """A Mug 1 m ahead of the corridor's start, a Cup (its look-alike) out of view behind."""
    scene = make_scene(
        CORRIDOR,
        [
            obj("Mug", 0.0, 1.0, y=1.0, size=0.1),
            obj("Cup", 0.0, 2.75 + 3.0, size=0.1),
            obj("Bowl", 0.0, 9.0),
        ],
    )
    noise = NoiseModel(look_alike_rate=0.3, clutter_rate=0.01)
    return make_world(scene, DetectorConfig(noise=noise), vocab=("Bowl", "Cup", "Mug"))


def test_per_view_rates_follow_the_table(mug_world):
    w, noise = mug_world, mug_world.detector.noise
    pose = w.graph.pose_id(Pose(0.0, 0.0, 0, 0))
    table = detection_table(w, noise)
    p_mug = instance_probabilities(w, noise)[0, 0]  # cell 0, instance 0 (the Mug)
    # Visible: reported if detected, or confused with nothing visible, or as clutter.
    expected = 1 - (1 - p_mug) * (1 - noise.clutter_rate)
    assert table.prob[pose, 2] == round(expected * PROB_SCALE)
    # Cup: not visible, its look-alike Mug is: rho * p_mug, plus clutter. Bowl: clutter only.
    assert table.prob[pose, 1] == round(
        (1 - (1 - noise.look_alike_rate * p_mug) * (1 - noise.clutter_rate)) * PROB_SCALE
    )
    assert table.prob[pose, 0] == round(noise.clutter_rate * PROB_SCALE)
    det = noisy_detections(table, np.full(len(SEEDS), pose), SEEDS)
    rates = det.mean(0)
    assert rates[2] == pytest.approx(expected, abs=0.02)
    assert rates[1] == pytest.approx(noise.look_alike_rate * p_mug, abs=0.02)
    assert rates[0] == pytest.approx(noise.clutter_rate, abs=0.005)


def test_env_detector_is_the_batched_function_and_keyed_by_seed_and_pose(mug_world):
    w = mug_world
    start = Pose(0.0, 0.0, 0, 0)
    table = detection_table(w, w.detector.noise)
    for seed in (3, 11):
        env = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 180, 0), seed=seed)
        env.reset()
        poses = np.arange(w.graph.n_poses)
        batched = noisy_detections(table, poses, np.full(len(poses), seed))
        # Any order, any number of calls: the report at a pose is the same.
        for p in poses[::-1]:
            np.testing.assert_array_equal(env.detector(int(p)), batched[p])
            np.testing.assert_array_equal(env.detector(int(p)), batched[p])
    other = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 180, 0), seed=12)
    other.reset()
    env = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 180, 0), seed=11)
    env.reset()
    rows = lambda e: np.array([e.detector(p) for p in range(w.graph.n_poses)])  # noqa: E731
    assert not np.array_equal(rows(env), rows(other))
    env.reset(seed=12)  # reseeding gives that seed's noise
    np.testing.assert_array_equal(rows(env), rows(other))
    # A concatenated table with offsets (the batched env's layout) gives the same reports.
    both = DetectionTable.concatenate([table, table])
    pid = w.graph.pose_id(start)
    np.testing.assert_array_equal(
        noisy_detections(
            both, np.array([pid]), np.array([11]), rows=np.array([w.graph.n_poses + pid])
        )[0],
        env.detector.__class__(w, np.random.default_rng(0), 11)(pid),
    )


def test_exact_detector_is_unchanged():
    w = load_world("FloorPlan1")
    env = GridNavEnv(w, "Toaster", seed=0)
    env.reset()
    for p in (0, 5, 100):  # the table's own row, no draw
        row = env.detector(p)
        assert np.shares_memory(row, w.visibility.categories)
        np.testing.assert_array_equal(row, w.visibility.categories[p])
    assert DetectorConfig().noisy is False and DetectorConfig(noise=NoiseModel()).noisy
    assert repr(DetectorConfig()) == repr(DetectorConfig(noise=NoiseModel()))  # priors' key
    assert DetectorConfig().geometry_key() == DetectorConfig(noise=NoiseModel()).geometry_key()


def test_realistic_noise_on_a_real_scene_misses_and_invents():
    w = load_world("FloorPlan1", DetectorConfig(noise=NoiseModel()))
    vis = w.visibility.categories
    det = noisy_detections(
        detection_table(w, w.detector.noise), np.arange(len(vis)), np.full(len(vis), 5)
    )
    recall = (det & vis).sum() / vis.sum()
    assert 0.6 < recall < 0.95
    assert 0.0 < (det & ~vis).sum() / len(vis) < 0.5  # false reports per view


def test_positions_exact_centre_noisy_near_it_and_clutter_in_view(mug_world, tmp_cache):
    w = mug_world
    pid = w.graph.pose_id(Pose(0.0, 0.0, 0, 0))
    exact = make_world(w.scene, DetectorConfig(), vocab=w.vocab)
    env = GridNavEnv(exact, "Mug", Pose(0.0, 0.0, 180, 0), seed=1)
    env.reset()
    pos = env.detector.positions(pid, np.array([False, False, True]))
    assert np.isnan(pos[:2]).all() and pos[2].tolist() == [0.0, 1.0]
    errs, cups, clutter = [], [], []
    for seed in range(300):
        noisy = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 180, 0), seed=seed)
        noisy.reset()
        p = noisy.detector.positions(pid, np.array([True, True, True]))
        errs.append(p[2] - [0.0, 1.0])
        cups.append(p[1])  # a confusion takes its look-alike's place
        clutter.append(p[0])
    errs = np.array(errs)
    assert np.mean(cups, axis=0) == pytest.approx([0.0, 1.0], abs=0.03)
    sigma = w.detector.noise.position_sigma + w.detector.noise.position_sigma_per_m * 1.0
    assert np.std(errs[:, 0]) == pytest.approx(sigma, rel=0.2)
    assert abs(errs.mean()) < 0.02
    clutter = np.array(clutter)  # Bowl: clutter, a point in the view (facing +z, range 1.5 m)
    r = np.hypot(clutter[:, 0], clutter[:, 1])
    assert (r < 1.5 + 4 * 0.2).all() and (clutter[:, 1] > -0.5).all()


def test_false_done_is_a_failed_done(mug_world):
    env = GridNavEnv(mug_world, "Mug", Pose(0.0, 0.0, 180, 0), seed=0)
    env.reset()
    assert not env.called_done
    env.step(Action.DONE)
    assert env.called_done and not env.success


def test_noise_model_refuses_bad_settings():
    with pytest.raises(ValueError, match="recall=1.5"):
        NoiseModel(recall=1.5)
    with pytest.raises(ValueError, match="half_size_deg"):
        NoiseModel(half_size_deg=0)
    with pytest.raises(ValueError, match="noise="):
        DetectorConfig(noise=3)
    assert DetectorConfig(noise={"recall": 0.5}).noise == NoiseModel(recall=0.5)
