"""The runtime for robots: a trained zone policy driven by a robot's own map, poses and
detections (:class:`Navigator`), and recorded episodes to check it against the simulator."""

from loat_graph.runtime.inputs import Detection, Landmark, RobotPose
from loat_graph.runtime.navigator import Goal, Navigator

__all__ = ["Detection", "Goal", "Landmark", "Navigator", "RobotPose"]
