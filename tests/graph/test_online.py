import numpy as np
import pytest

from loat_graph.graph import OnlineZoneGraph, ZoneSettings, build_zone_graph


def test_update_blends_only_the_agents_zone(world) -> None:
    g = build_zone_graph(
        world.scene, world, ZoneSettings(n_zones=2)
    )  # landmarks: Apple not recorded
    before = g.features.copy()
    online = OnlineZoneGraph(g, alpha=0.5)
    pose = int(g.members(1)[0])
    zone = online.update(pose, np.array([True, False, True, False]))
    assert zone == 1
    assert np.array_equal(
        online.features[1], np.array([0.5, 0.125, 0.5 * (1 + 5 / 12), 0], dtype=np.float32)
    )
    assert np.array_equal(online.features[0], before[0])
    assert online.seen.tolist() == [True, False, True, False]
    assert online.visited.tolist() == [False, True]
    assert online.attached == {"Apple": 1}  # Sink already had a zone offline
    assert online.object_zone == {"Fridge": 0, "Sink": 1, "Apple": 1}
    online.update(int(g.members(0)[0]), np.array([True, False, False, False]))
    assert online.attached == {"Apple": 1}  # attached where first seen
    assert np.array_equal(g.features, before)  # the offline graph is never mutated
    online.reset()
    assert np.array_equal(online.features, before)
    assert not online.seen.any() and not online.visited.any() and online.attached == {}


def test_update_refuses_bad_input(world) -> None:
    online = OnlineZoneGraph(build_zone_graph(world.scene, world, ZoneSettings(n_zones=2)))
    with pytest.raises(ValueError, match="shape \\(3,\\), expected \\(4,\\)"):
        online.update(0, np.zeros(3, dtype=bool))
    with pytest.raises(ValueError, match="pose id 192 outside"):
        online.update(192, np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="alpha=2"):
        OnlineZoneGraph(online.graph, alpha=2)
