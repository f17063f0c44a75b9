import numpy as np

from loat_graph.graph import hoz_distance, hoz_kmeans, make_contiguous, position_kmeans


def test_hoz_distance_by_hand() -> None:
    x = np.array([[1.0, 0.0], [0.0, 0.0]])
    c = np.array([[1.0, 0.0], [0.5, 0.5]])
    d = hoz_distance(x, c)
    assert np.allclose(
        d, [[0.0 + 1 / 1.1, np.sqrt(0.5) + 1 / 0.6], [1.0 + 10.0, np.sqrt(0.5) + 10.0]]
    )


def test_hoz_kmeans_never_leaves_a_cluster_empty() -> None:
    # Two distinct views and four clusters: HOZ's random re-seeding would leave some empty.
    x = np.array([[1, 0]] * 5 + [[0, 1]] * 5, dtype=float)
    labels, centers = hoz_kmeans(x, 4, np.random.default_rng(0))
    assert sorted(np.bincount(labels, minlength=4).tolist()) != [0, 0, 5, 5]
    assert (np.bincount(labels, minlength=4) > 0).all()
    assert centers.shape == (4, 2)


def test_position_kmeans_is_deterministic_for_a_seed() -> None:
    rng = np.random.default_rng(3)
    pos, obs = rng.random((40, 2)) * 4, rng.random((40, 5))
    a = position_kmeans(pos, obs, 5, np.random.default_rng(7))
    b = position_kmeans(pos, obs, 5, np.random.default_rng(7))
    assert np.array_equal(a, b) and len(np.unique(a)) == 5


def test_make_contiguous_moves_a_stray_cell() -> None:
    cells = np.array([(x, 0) for x in range(5)])
    labels = np.array([0, 0, 1, 1, 0])  # cell 4 is cut off from zone 0
    assert make_contiguous(cells, labels, 2).tolist() == [0, 0, 1, 1, 1]
