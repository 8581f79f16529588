"""The planner: dimmer levels, doors, flaps and cone angles that meet a lighting brief.

:func:`plan` (scene, brief) → :class:`PlanResult`. The brief's dataclasses are in
:mod:`twin.plan.brief`; the linear rows in :mod:`twin.plan.rows`; the exact output solve in
:mod:`twin.plan.solve`; the geometric search in :mod:`twin.plan.search`.
"""

from twin.plan.brief import (
    Band,
    Brief,
    Budget,
    LampFreedom,
    LuxWish,
    Ratio,
    Spill,
    Uniformity,
)
from twin.plan.result import PlanResult, WishOutcome
from twin.plan.search import plan

__all__ = ["Band", "Brief", "Budget", "LampFreedom", "LuxWish", "PlanResult", "Ratio", "Spill",
           "Uniformity", "WishOutcome", "plan"]
