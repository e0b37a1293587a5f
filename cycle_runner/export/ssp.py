"""The SSP 1.0 archive of one assembly cycle: SystemStructure.ssd wiring the player,
controller and plant FMUs name for name, a parameter-value file (.ssv) per FMU with the
scenario's values, and the FMUs under resources/.

Connections: player q_ref, dq_ref, ddq_ref -> controller; player F_contact -> plant;
plant q, dq -> controller; controller tau -> plant. The default experiment runs the
cycle once (stop time = rows x step) and names the fixed step for libcosim (its
com.opensimulationplatform annotation); every .ssv holds one parameter set, named
PARAMETER_SET, so tools that apply sets by name (Ecos) take all three at once.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import quoteattr

from ..fmus import BuiltFMU
from ..variables import ModelVariables

PARAMETER_SET = "scenario"
SSD_NAMESPACES = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')
# element names of the three FMUs in the system, by kind
ELEMENTS = {"player": "player", "controller": "controller", "plant": "plant"}


def connections(ndof: int) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of every wire."""
    wires = []
    for base, src, dst in (("q_ref", "player", "controller"), ("dq_ref", "player", "controller"),
                           ("ddq_ref", "player", "controller"), ("q", "plant", "controller"),
                           ("dq", "plant", "controller"), ("tau", "controller", "plant")):
        wires += [(src, f"{base}[{k}]", dst, f"{base}[{k}]") for k in range(1, ndof + 1)]
    wires += [("player", f"F_contact[{k}]", "plant", f"F_contact[{k}]") for k in (1, 2, 3)]
    return wires


def _value(type_: str, value: object) -> str:
    if type_ == "Real":
        return repr(float(value))  # type: ignore[arg-type]
    if type_ == "Integer":
        return str(int(value))  # type: ignore[call-overload]
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def parameter_values(model: ModelVariables, values: Mapping[str, object]) -> str:
    """An .ssv file: the parameters among `values` (base name -> value), one per scalar."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
             f' version="1.0" name="{PARAMETER_SET}">', "  <ssv:Parameters>"]
    params = {k: v for k, v in values.items() if model.variable(k).causality == "parameter"}
    for s, v in model.assignments(params):
        lines.append(f"    <ssv:Parameter name={quoteattr(s.name)}>"
                     f"<ssv:{s.type} value={quoteattr(_value(s.type, v))}/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def system_structure(name: str, fmus: Mapping[str, BuiltFMU], step: float, stop_time: float) -> str:
    """SystemStructure.ssd of the three FMUs (kind -> BuiltFMU)."""
    ndof = fmus["plant"].ndof
    wires = connections(ndof)
    kinds = {"input": set(), "output": set()}  # (element, connector)
    for se, sc, ee, ec in wires:
        kinds["output"].add((se, sc))
        kinds["input"].add((ee, ec))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription {SSD_NAMESPACES} version="1.0" name={quoteattr(name)}>',
             f'  <ssd:System name={quoteattr(name)} description="one assembly cycle: reference player, '
             'trajectory controller, elastic-joint arm">',
             "    <ssd:Elements>"]
    for kind, element in ELEMENTS.items():
        built = fmus[kind]
        lines.append(f'      <ssd:Component name="{element}" type="application/x-fmu-sharedlibrary"'
                     f' source="resources/{built.path.name}">')
        lines.append("        <ssd:Connectors>")
        for s in built.model.scalars():
            for kind_ in ("input", "output"):
                if (element, s.name) in kinds[kind_]:
                    unit = f" unit={quoteattr(s.unit)}" if s.unit else ""
                    lines.append(f"          <ssd:Connector name={quoteattr(s.name)} kind=\"{kind_}\">"
                                 f"<ssc:Real{unit}/></ssd:Connector>")
        lines.append("        </ssd:Connectors>")
        lines.append("        <ssd:ParameterBindings>")
        lines.append(f'          <ssd:ParameterBinding source="resources/{element}.ssv"/>')
        lines.append("        </ssd:ParameterBindings>")
        lines.append("      </ssd:Component>")
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    lines += [f'      <ssd:Connection startElement="{se}" startConnector="{sc}" endElement="{ee}"'
              f' endConnector="{ec}"/>' for se, sc, ee, ec in wires]
    lines += ["    </ssd:Connections>", "  </ssd:System>",
              f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}">',
              "    <ssd:Annotations>",
              '      <ssc:Annotation type="com.opensimulationplatform">',
              f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step!r}"/></osp:Algorithm>',
              "      </ssc:Annotation>",
              "    </ssd:Annotations>",
              "  </ssd:DefaultExperiment>",
              "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def write_ssp(path: Path, name: str, fmus: Mapping[str, BuiltFMU],
              starts: Mapping[str, Mapping[str, object]], step: float, stop_time: float) -> Path:
    """The .ssp archive at `path`: SystemStructure.ssd, resources/<element>.ssv and the FMUs."""
    part = path.with_name(path.name + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", system_structure(name, fmus, step, stop_time))
        for kind, element in ELEMENTS.items():
            z.writestr(f"resources/{element}.ssv", parameter_values(fmus[kind].model, starts[kind]))
            z.write(fmus[kind].path, f"resources/{fmus[kind].path.name}")
    part.replace(path)
    return path
