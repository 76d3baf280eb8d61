"""Rules of FMI 2.0 that a modelDescription.xml must keep: its schema and beyond.

The schema is the standard's XSD, shipped in ``fmi2/schema/`` with its licence
(validated with lxml where it is installed: fmpy, the tests' FMI tool, brings
it). Beyond it, the semantic rules of the standard (FMI 2.0.3, section 2.2)
that an importer relies on, checked on every FMU ``export-fmu`` writes before
it is packed:

- value references unique per type, names unique;
- a legal combination of causality, variability and initial (section 2.2.7,
  the table of combinations), with ``start`` where it is required and not
  where it is forbidden;
- ``min <= start <= max`` where they are given;
- every output listed in ``ModelStructure/Outputs`` and every calculated
  variable (the outputs of initial "calculated" among them) in
  ``InitialUnknowns``, and nothing else, each index 1-based over
  ``ModelVariables``;
- every unit a variable names declared, each with a ``BaseUnit`` whose SI
  exponents are those of its name (:mod:`wmrgen.spec._units`);
- a ``DefaultExperiment`` step size above 0.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from importlib.resources import files

from ..errors import UnitError
from ..spec._units import BASE_UNITS, exponents

#: (causality, variability) -> the initial values allowed (None: the attribute is absent);
#: the first is the default. FMI 2.0.3, section 2.2.7 (the rows this kind of FMU uses:
#: parameters, inputs, outputs, locals).
ALLOWED_INITIAL = {
    ("parameter", "fixed"): ("exact",), ("parameter", "tunable"): ("exact",),
    ("input", "discrete"): (None,), ("input", "continuous"): (None,),
    ("output", "constant"): ("exact",), ("output", "discrete"): ("calculated", "exact"),
    ("output", "continuous"): ("calculated", "exact"),
    ("local", "discrete"): ("calculated", "exact"), ("local", "continuous"): ("calculated", "exact"),
}


def schema_problems(text: str) -> list[str] | None:
    """What the FMI 2.0 XSD finds wrong in ``text`` (empty: none); None without lxml."""
    try:
        from lxml import etree
    except ImportError:
        return None
    folder = files(__package__) / "fmi2" / "schema"
    schema = etree.XMLSchema(etree.parse(str(folder / "fmi2ModelDescription.xsd")))
    if schema.validate(etree.fromstring(text.encode())):
        return []
    return [f"schema: line {e.line}: {e.message}" for e in schema.error_log]


def check_model_description(text: str) -> list[str]:
    """Every rule of the module docstring that ``text`` breaks (empty: none)."""
    root = ET.fromstring(text)
    problems = list(schema_problems(text) or [])
    variables = list(root.iter("ScalarVariable"))
    seen_names, seen_refs = set(), set()
    for variable in variables:
        name = variable.get("name")
        kind = next((c.tag for c in variable if c.tag in ("Real", "Integer", "Boolean",
                                                          "String", "Enumeration")), None)
        ref = (kind, variable.get("valueReference"))
        if name in seen_names:
            problems.append(f"{name}: two variables share this name")
        if ref in seen_refs:
            problems.append(f"{name}: value reference {ref[1]} of {kind} is taken")
        seen_names.add(name)
        seen_refs.add(ref)
        problems += _combination(variable)
    problems += _structure(root, variables)
    problems += _units(root)
    experiment = root.find("DefaultExperiment")
    if experiment is not None and experiment.get("stepSize") is not None \
            and not float(experiment.get("stepSize")) > 0:
        problems.append("DefaultExperiment: stepSize must be > 0")
    return problems


def _combination(variable) -> list[str]:
    name = variable.get("name")
    causality = variable.get("causality", "local")
    variability = variable.get("variability", "continuous")
    allowed = ALLOWED_INITIAL.get((causality, variability))
    if allowed is None:
        return [f"{name}: causality {causality!r} with variability {variability!r} is not "
                "a combination of FMI 2.0"]
    initial = variable.get("initial", allowed[0])
    if initial not in allowed:
        return [f"{name}: initial {initial!r} is not allowed for {causality} {variability} "
                f"(allowed: {', '.join(str(a) for a in allowed)})"]
    problems = []
    value = next(iter(variable), None)
    start = None if value is None else value.get("start")
    if causality in ("parameter", "input") or initial == "exact":
        if start is None:
            problems.append(f"{name}: a {causality} with initial {initial} needs a start value")
    elif initial == "calculated" and start is not None:
        problems.append(f"{name}: a calculated variable may not have a start value")
    if value is not None and start is not None:
        low, high = value.get("min"), value.get("max")
        if low is not None and float(start) < float(low):
            problems.append(f"{name}: start {start} is below min {low}")
        if high is not None and float(start) > float(high):
            problems.append(f"{name}: start {start} is above max {high}")
        if low is not None and high is not None and float(low) > float(high):
            problems.append(f"{name}: min {low} is above max {high}")
    return problems


def _structure(root, variables) -> list[str]:
    problems = []
    structure = root.find("ModelStructure")
    outputs = {i + 1 for i, v in enumerate(variables) if v.get("causality") == "output"}
    calculated = {i + 1 for i, v in enumerate(variables)
                  if v.get("initial") == "calculated" or
                  (v.get("causality") == "output" and v.get("initial") is None)}
    listed = lambda tag: ([int(u.get("index")) for u in structure.find(tag).iter("Unknown")]
                          if structure is not None and structure.find(tag) is not None else [])
    named = lambda i: variables[i - 1].get("name") if 0 < i <= len(variables) else f"index {i}"
    for tag, required in (("Outputs", outputs), ("InitialUnknowns", calculated)):
        found = listed(tag)
        for index in sorted(required - set(found)):
            problems.append(f"ModelStructure/{tag}: {named(index)} is missing")
        for index in sorted(set(found) - required):
            problems.append(f"ModelStructure/{tag}: {named(index)} does not belong there")
        if len(found) != len(set(found)):
            problems.append(f"ModelStructure/{tag}: an index is listed twice")
    return problems


def _units(root) -> list[str]:
    problems = []
    declared = {}
    for unit in root.iter("Unit"):
        name, base = unit.get("name"), unit.find("BaseUnit")
        declared[name] = unit
        if base is None:
            problems.append(f"unit {name!r}: no BaseUnit")
            continue
        unknown = set(base.attrib) - set(BASE_UNITS) - {"factor", "offset"}
        if unknown:
            problems.append(f"unit {name!r}: BaseUnit attributes {sorted(unknown)} are not FMI's")
        given = {k: int(v) for k, v in base.attrib.items() if k in BASE_UNITS and int(v)}
        factor = float(base.get("factor", 1.0))
        try:
            expected = exponents(name)
        except UnitError as exc:
            problems.append(f"unit {name!r}: {exc}")
            continue
        if given != expected or factor != 1.0:
            problems.append(f"unit {name!r}: BaseUnit {given} (factor {factor:g}) is not its "
                            f"name's {expected}")
    for value in root.iter("Real"):
        unit = value.get("unit")
        if unit is not None and unit not in declared:
            problems.append(f"unit {unit!r} is used but not declared in UnitDefinitions")
    return problems
