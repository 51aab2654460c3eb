"""Mass-weighted multirotor delivery routing (paper Eq. 35): exact methods, search, bounds.

Build a :class:`ProblemData`, call :func:`solve`, check with :func:`evaluate`. Every leg,
stop, take-off and landing is priced by the problem's one :class:`CostModel`
(``data.cost``; paper Eq. 35 in still air, the energy core's wind and vertical-flight
physics otherwise). This package never imports ``app``; it depends on the energy core,
numpy, scipy and the solvers' libraries only.
"""

from routing.check.evaluate import Evaluation, evaluate
from routing.model.cost_model import CostModel, LegPrice, SortiePrice, StopPrice
from routing.model.problem_data import ProblemData, VehicleType
from routing.model.result import Result, Sortie
from routing.solve import keeps_candidates, solve

__all__ = [
    "CostModel",
    "Evaluation",
    "LegPrice",
    "ProblemData",
    "Result",
    "Sortie",
    "SortiePrice",
    "StopPrice",
    "VehicleType",
    "evaluate",
    "keeps_candidates",
    "solve",
]
