"""The registry of angle definitions, and the one list of column names per output.

Two kinds of entries, each declared once:

* an :class:`OutputFamily` (the joint angles, the pelvis and foot progression angles, the
  kinetics) names its outputs (``LHipAngles`` ...) and, per output, the column each
  component is written under in the frame tables (``LHipFlexion``) and which components
  the cycle tables keep (``HipFlexion``: the same name without the side);
* an :class:`AngleDefinition` (``seed``, ``nexus``) names how it computes (a function of
  the trial), the families it produces, the markers it needs and the parameters it takes.

The pipeline (:func:`gaitangles.pipeline.compute_angles`, the frame table), the cycle
tables, batch, compare, report and the CLI's ``--definition`` choices read them from here,
so that adding a definition is a :func:`register` call beside its own module, and adding
an output family is one more :class:`OutputFamily`.

This module sits at the top of the models layer: it imports the constants of the modules
that declare them (angles, kinetics) and imports each definition's own module only when
the definition computes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .angles import JOINT_COMPONENTS, JOINTS, SEED_MARKERS
from .errors import UnknownDefinitionError, UnsupportedParameterError
from .kinetics import KINETIC_OUTPUTS, KINETIC_POWERS
from .trial import Trial

__all__ = [
    "Variable",
    "OutputFamily",
    "AngleDefinition",
    "JOINT_ANGLES",
    "PELVIS_FOOT",
    "KINETICS",
    "DERIVED_KINETICS",
    "SIDES",
    "BUILTIN_NAMES",
    "register",
    "unregister",
    "get_definition",
    "definition_names",
    "definitions",
    "angle_families",
    "label_columns",
]

#: The sides, in table order.
SIDES: tuple[str, str] = ("L", "R")


@dataclasses.dataclass(frozen=True)
class Variable:
    """One output of a family, per side.

    Attributes
    ----------
    label : str
        The output label without its side (``"HipAngles"``: ``LHipAngles``, ``RHipAngles``).
    columns : tuple of str
        Per component of the (n_frames, 3) array, the column name without the side
        (``"HipFlexion"``), or ``""`` for a component that is not written (the X and Y of a
        power, which Nexus stores in Z).
    cycle : tuple of int, optional
        The components the cycle tables keep; by default every written one.
    """

    label: str
    columns: tuple[str, ...]
    cycle: tuple[int, ...] | None = None

    def cycle_components(self) -> tuple[int, ...]:
        """The components the cycle tables keep, in order."""
        if self.cycle is not None:
            return self.cycle
        return tuple(k for k, c in enumerate(self.columns) if c)


@dataclasses.dataclass(frozen=True)
class OutputFamily:
    """A group of outputs that tables write together, with its columns in order.

    Attributes
    ----------
    name : str
        In words (``"joint angles"``).
    variables : tuple of Variable
    side_major : bool
        Column order: every variable of the left side, then of the right (True, the joint
        angles and kinetics), or each variable left then right (False, Nexus's order of
        the pelvis and foot progression outputs).
    unit : str
        Of the values (``"deg"``; mixed families say so in words).
    """

    name: str
    variables: tuple[Variable, ...]
    side_major: bool = True
    unit: str = "deg"

    def _pairs(self) -> list[tuple[str, Variable]]:
        if self.side_major:
            return [(s, v) for s in SIDES for v in self.variables]
        return [(s, v) for v in self.variables for s in SIDES]

    def labels(self) -> tuple[str, ...]:
        """The output labels with their side (``LHipAngles`` ...), in table order."""
        return tuple(s + v.label for s, v in self._pairs())

    def label_columns(self) -> dict[str, tuple[tuple[int, str], ...]]:
        """Per output label, its written ``(component, column)`` pairs, in table order."""
        return {s + v.label: tuple((k, s + c) for k, c in enumerate(v.columns) if c)
                for s, v in self._pairs()}

    def frame_columns(self) -> tuple[str, ...]:
        """The columns of the frame tables (``LHipFlexion`` ...), in order."""
        return tuple(c for cols in self.label_columns().values() for _, c in cols)

    def cycle_variables(self) -> tuple[tuple[str, int, str], ...]:
        """Per side: ``(label without side, component, column)`` of the cycle tables."""
        return tuple((v.label, k, v.columns[k]) for v in self.variables
                     for k in v.cycle_components())

    def cycle_columns(self) -> tuple[str, ...]:
        """The columns of the cycle tables (``HipFlexion`` ...), in order."""
        return tuple(c for _, _, c in self.cycle_variables())


#: The 18 joint angles (hip, knee, ankle: flexion, adduction, rotation per side), degrees.
JOINT_ANGLES = OutputFamily(
    "joint angles",
    tuple(Variable(f"{j}Angles", tuple(f"{j}{c}" for c in JOINT_COMPONENTS)) for j in JOINTS),
)

#: Nexus's pelvis and foot progression angles (against the progression frame), degrees.
#: The cycle tables keep only the transverse component of foot progression (the foot
#: progression angle); the frame tables keep all three.
PELVIS_FOOT = OutputFamily(
    "pelvis and foot progression angles",
    (
        Variable("PelvisAngles", ("PelvisTilt", "PelvisObliquity", "PelvisRotation")),
        Variable("FootProgressAngles", ("FootProgressX", "FootProgressY",
                                        "FootProgressRotation"), cycle=(2,)),
    ),
    side_major=False,
)

#: Plug-in Gait kinetics (forces N/kg, moments N.mm/kg, powers W/kg in Z only), the pinned
#: columns of ``gaitangles kinetics`` (:mod:`gaitangles.kinetics`).
KINETICS = OutputFamily(
    "kinetics",
    tuple(Variable(o, (f"{o}X", f"{o}Y", f"{o}Z")) for o in KINETIC_OUTPUTS)
    + tuple(Variable(p, ("", "", p)) for p in KINETIC_POWERS),
    unit="N/kg, N.mm/kg, W/kg",
)

#: Outputs the kinetics page derives from the kinetics: the ground reaction along the
#: trial's progression direction, % body weight, + anterior (``ForeAftGRF``, computed by
#: :func:`gaitangles.kinetics.fore_aft_grf`; Vicon stores no such output, so compare skips it).
DERIVED_KINETICS = OutputFamily(
    "derived kinetics",
    (Variable("ForeAftGRF", ("", "", "ForeAftGRF")),),
    unit="% BW",
)

#: Families that are not produced by an angle definition (searched by :func:`label_columns`).
_OTHER_FAMILIES: tuple[OutputFamily, ...] = (KINETICS,)

Compute = Callable[..., Mapping[str, NDArray[np.float64]]]
ComputeMany = Callable[[Sequence[Trial]], list[dict[str, NDArray[np.float64]]] | None]


@dataclasses.dataclass(frozen=True)
class AngleDefinition:
    """One way of computing the angles of a trial.

    Attributes
    ----------
    name : str
        What ``definition=`` and ``--definition`` take.
    compute : callable
        ``compute(trial, *, strict, **parameters) -> {label: (n_frames, 3) degrees}``:
        labels of :attr:`families`, a missing marker raising
        :class:`~gaitangles.errors.MissingMarkerError` when ``strict``.
    families : tuple of OutputFamily
        The families its outputs belong to; the tables write :data:`JOINT_ANGLES` (NaN
        where not computed), then the others in this order.
    markers : tuple of str
        The markers it needs (its reduced set); a label among them stored twice in a trial
        is refused (:func:`gaitangles.pipeline.refuse_duplicate_labels`).
    parameters : tuple of str
        The keyword parameters ``compute`` takes besides ``strict``; any other raises
        :class:`~gaitangles.errors.UnsupportedParameterError`.
    summary : str
        One sentence for the ``--definition`` help.
    bones : bool
        It builds the segments from the Plug-in Gait bones (``xxxO/L/P``) when the trial
        has them: the readers must give it every label (not only :attr:`markers`), and
        the gap report names the bones.
    continuous : bool
        Its outputs are kept continuous beyond +-180 deg (compare then does not wrap the
        differences).
    check : callable, optional
        ``check(trial)`` issues the warnings the definition's results call for (the seed's
        knee rotation including the tibial torsion).
    compute_many : callable, optional
        ``compute_many(trials) -> [angles per trial] or None``: the same results as
        ``compute`` (strict) for several trials at once, which batch uses per chunk; None
        when it cannot (the trials are then computed one by one).
    """

    name: str
    compute: Compute
    families: tuple[OutputFamily, ...]
    markers: tuple[str, ...]
    parameters: tuple[str, ...] = ()
    summary: str = ""
    bones: bool = False
    continuous: bool = False
    check: Callable[[Trial], None] | None = None
    compute_many: ComputeMany | None = None

    def outputs(self) -> tuple[str, ...]:
        """The output labels it can produce, in table order."""
        return tuple(lab for f in self.families for lab in f.labels())

    def table_families(self) -> tuple[OutputFamily, ...]:
        """:data:`JOINT_ANGLES` first (the tables always hold the 18 angles), then the
        definition's other families."""
        return (JOINT_ANGLES, *(f for f in self.families if f is not JOINT_ANGLES))

    def frame_columns(self) -> tuple[str, ...]:
        """The angle columns of its frame tables, in order."""
        return tuple(c for f in self.table_families() for c in f.frame_columns())

    def cycle_columns(self) -> tuple[str, ...]:
        """The angle columns of its cycle tables, in order."""
        return tuple(c for f in self.table_families() for c in f.cycle_columns())

    def check_parameters(self, given: Mapping[str, object]) -> None:
        """Refuse a parameter it does not take.

        Raises
        ------
        UnsupportedParameterError
            Naming the parameter, the definition, what it takes and which definitions
            take the parameter.
        """
        for key in given:
            if key in self.parameters:
                continue
            takes = ", ".join(self.parameters) if self.parameters else "no parameter"
            others = [d.name for d in _REGISTRY.values() if key in d.parameters]
            where = (f"; the {' and '.join(others)} definition{'s' if len(others) > 1 else ''}"
                     f" take{'' if len(others) > 1 else 's'} it" if others else "")
            raise UnsupportedParameterError(
                f"{key}: not a parameter of the {self.name} definition (it takes "
                f"{takes}){where}")


_REGISTRY: dict[str, AngleDefinition] = {}


def register(definition: AngleDefinition, *, replace: bool = False) -> AngleDefinition:
    """Add an angle definition (the CLI's ``--definition`` choices, batch, cycles ...).

    Raises
    ------
    ValueError
        A definition of that name exists and ``replace`` is False; the name is empty or
        has spaces; it produces no family; it declares ``strict`` as a parameter of its
        own (every definition takes it).
    """
    if not definition.name or definition.name.split() != [definition.name]:
        raise ValueError(f"an angle definition's name is one word, got {definition.name!r}")
    if not definition.families:
        raise ValueError(f"the {definition.name} definition produces no output family")
    if "strict" in definition.parameters:
        raise ValueError(f"the {definition.name} definition lists 'strict' among its "
                         "parameters: every definition takes it, list only its own")
    if definition.name in _REGISTRY and not replace:
        raise ValueError(f"an angle definition named {definition.name!r} is registered "
                         "already; pass replace=True to replace it")
    _REGISTRY[definition.name] = definition
    return definition


def unregister(name: str) -> None:
    """Remove a definition (a test's own); unknown names are ignored."""
    _REGISTRY.pop(name, None)


def definition_names() -> tuple[str, ...]:
    """The registered definitions' names, in registration order."""
    return tuple(_REGISTRY)


def definitions() -> tuple[AngleDefinition, ...]:
    """The registered definitions, in registration order."""
    return tuple(_REGISTRY.values())


def get_definition(name: str) -> AngleDefinition:
    """The definition registered as ``name``.

    Raises
    ------
    UnknownDefinitionError
        Naming the registered ones.
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        names = ", ".join(repr(n) for n in _REGISTRY)
        raise UnknownDefinitionError(
            f"definition must be one of {names}, got {name!r}") from None


def angle_families() -> tuple[OutputFamily, ...]:
    """Every family a registered definition produces, :data:`JOINT_ANGLES` first."""
    out: list[OutputFamily] = [JOINT_ANGLES]
    for d in _REGISTRY.values():
        out += [f for f in d.families if f not in out]
    return tuple(out)


def label_columns(label: str) -> tuple[tuple[int, str], ...] | None:
    """The ``(component, column)`` pairs of an output label, from its family; None when
    no registered family declares it."""
    for fam in (*angle_families(), *_OTHER_FAMILIES):
        cols = fam.label_columns().get(label)
        if cols is not None:
            return cols
    return None


# --------------------------------------------------------------------------- built-ins
def _seed(trial: Trial, *, strict: bool = True) -> Mapping[str, NDArray[np.float64]]:
    from .pipeline import seed_trial_angles

    return seed_trial_angles(trial, strict=strict)


def _seed_check(trial: Trial) -> None:
    from .pipeline import warn_knee_torsion

    warn_knee_torsion(trial)


def _seed_many(trials: Sequence[Trial]) -> list[dict[str, NDArray[np.float64]]] | None:
    from .pipeline import seed_angles_together

    return seed_angles_together(trials)


def _nexus(trial: Trial, *, strict: bool = True, **parameters: Any
           ) -> Mapping[str, NDArray[np.float64]]:
    from .plugin_gait.nexus import nexus_angles

    return nexus_angles(trial, strict=strict, **parameters)


#: Every marker of the seed's formulas (19)-(39), in the order of its segments.
_SEED_SET: tuple[str, ...] = tuple(dict.fromkeys(m for ms in SEED_MARKERS.values() for m in ms))

register(AngleDefinition(
    name="seed",
    compute=_seed,
    families=(JOINT_ANGLES,),
    markers=_SEED_SET,
    summary="the 18 angles by formulas (1)-(39) on Plug-in Gait's virtual markers "
    "(knee rotation includes the tibial torsion)",
    check=_seed_check,
    compute_many=_seed_many,
))

register(AngleDefinition(
    name="nexus",
    compute=_nexus,
    families=(JOINT_ANGLES, PELVIS_FOOT),
    markers=_SEED_SET,
    parameters=("tibial_torsion", "progression", "prefer"),
    summary="what Vicon Nexus writes (knee against the untorsioned tibia, plus pelvis and "
    "foot progression)",
    bones=True,
    continuous=True,
))

#: The definitions this module registers on import (every process has them; one registered
#: later is sent to batch's worker processes with the work).
BUILTIN_NAMES: tuple[str, ...] = definition_names()
