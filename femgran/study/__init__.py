"""The study: scenes (TOML), the plan of the minimal work, the run, and the hypothesis test.

:func:`~femgran.study.scene.load_scene` -> :func:`~femgran.study.plan.plan_scene`
-> :func:`~femgran.study.run.run_study` -> a typed
:class:`~femgran.study.run.StudyResult` (its ``hypothesis`` a
:class:`~femgran.study.hypothesis.Hypothesis`, its ``joint`` the joint test's
:class:`~femgran.study.joint.JointResult` — the study's answer — and its ``explanations`` the
single-unknown sweep's :class:`~femgran.study.competing.CompetingExplanations`, a diagnostic), which
:mod:`femgran.report` renders.
"""

from .competing import CompetingExplanations, competing_explanations
from .explanations import HypothesisVerdict, ObservableCheck, Variant, VariantFit
from .hypothesis import Hypothesis, MagnetHypothesis
from .joint import HypothesisRegion, JointResult, joint_test
from .measurements import PAPER_MEASUREMENTS, JointSettings, Measurement
from .observables import PAPER_OBSERVABLES, HypothesesSettings, Observable
from .plan import FemJob, Plan, plan_scene, setup_for
from .run import MagnetResult, StudyResult, run_study
from .scene import Scene, SceneError, default_scene_path, load_scene, parse_scene

__all__ = ["Scene", "SceneError", "load_scene", "parse_scene", "default_scene_path", "FemJob", "Plan",
           "plan_scene", "setup_for", "MagnetResult", "StudyResult", "run_study", "Hypothesis",
           "MagnetHypothesis", "CompetingExplanations", "competing_explanations",
           "HypothesisVerdict", "ObservableCheck", "Variant", "VariantFit", "Observable", "HypothesesSettings",
           "PAPER_OBSERVABLES", "JointResult", "HypothesisRegion", "joint_test", "JointSettings", "Measurement",
           "PAPER_MEASUREMENTS"]
