"""The regression gate's plain data: thresholds, checks, their outcomes and results.

`check.gate` parses files into these and runs them; `check.output` prints and
writes them (table, JUnit XML, Markdown).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from pathlib import Path

from shadowcheck.model.scene_params import NO_PARAMS, SceneParams

OPERATORS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt, "==": operator.eq}


@dataclass(frozen=True)
class Threshold:
    metric: str
    op: str
    bound: float
    text: str

    def evaluate(self, value) -> tuple[bool, float]:
        """(passed, margin): margin > 0 is headroom, < 0 is by how much it failed (nan: no value)."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            return False, math.nan
        if math.isnan(v):
            return False, math.nan
        passed = bool(OPERATORS[self.op](v, self.bound))
        if self.op in ("<=", "<"):
            margin = self.bound - v
        elif self.op in (">=", ">"):
            margin = v - self.bound
        else:
            margin = -abs(v - self.bound)
        return passed, margin


@dataclass
class CheckSpec:
    index: int
    name: str
    kind: str
    scene: Path
    scene_text: str
    sensor: int
    light: int
    width: int | None
    height: int | None
    config: dict
    thresholds: list[Threshold]
    params: SceneParams = NO_PARAMS  # the scene's -D values and -a folders ([defaults] under the check's own)
    engine: dict | None = None  # an engine check's EngineInputs fields (check/engine.py); None: a technique check
    camera_path: Path | None = None  # a camera path file (`path = ...`): the check runs pipeline.path.run_path

    @property
    def where(self) -> str:
        return f"check[{self.index}] ({self.name})"


@dataclass
class CheckConfig:
    path: Path
    checks: list[CheckSpec]
    reference: Path | None = None


@dataclass
class Outcome:
    threshold: Threshold
    value: float | None
    passed: bool
    margin: float
    note: str = ""


@dataclass
class CheckResult:
    spec: CheckSpec
    record: dict | None
    outcomes: list[Outcome] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0
    command: str = ""

    @property
    def passed(self) -> bool:
        return self.error is None and all(o.passed for o in self.outcomes)
