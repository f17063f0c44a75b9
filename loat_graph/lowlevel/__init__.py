"""Low-level learned baselines (one of the six actions per step): SAVN's non-adaptive A3C and
HOZ's own design with the prior-graph sub-goal zone."""

from loat_graph.lowlevel.method import LowLevelMethod
from loat_graph.lowlevel.model import LowLevelInput, LowLevelPolicy, StepOutput

__all__ = ["LowLevelInput", "LowLevelMethod", "LowLevelPolicy", "StepOutput"]
