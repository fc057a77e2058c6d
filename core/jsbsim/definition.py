"""The JSBSim aircraft definition the truth flies: a copy of the shipped XML whose lift and drag
functions are multiplied by two properties, `sfe/lift-scale` and `sfe/drag-scale`.

Icing (seed 000 Sec. 4.1.1: all lift terms times a factor, all drag terms times another) is thus
applied to JSBSim's own aerodynamics, each coefficient function of the LIFT and DRAG axes scaled
inside the model, so that the aircraft's dynamics, its logged forces and anything JSBSim derives
from them (its trim, `aero/cl-squared` in the induced drag) see the same impaired airframe. The copy
also drops the top-level `<output>` and `<input>` elements (files and sockets a model may declare: a second
instance in one process would fail to bind them). It lives under the user cache
(~/.cache/sfe/jsbsim/<version>/), with the wheel's engine/ and systems/ folders linked beside it.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

LIFT_SCALE = "sfe/lift-scale"
DRAG_SCALE = "sfe/drag-scale"
_AXIS_SCALE = {"LIFT": LIFT_SCALE, "DRAG": DRAG_SCALE}


def jsbsim_module():
    """The `jsbsim` package, with a message saying how to get it when it is missing."""
    try:
        import jsbsim
    except ImportError:
        raise ValueError("the JSBSim truth needs the jsbsim package: pip install jsbsim (or .[test])") from None
    return jsbsim


def scaled_definition(xml_text: str) -> str:
    """The aircraft XML with every LIFT and DRAG axis function's top-level operation multiplied by
    the axis's scale property (module docstring)."""
    root = ET.fromstring(xml_text)
    for child in root.findall("output") + root.findall("input"):  # top level: files and sockets
        root.remove(child)
    aero = root.find("aerodynamics")
    if aero is None:
        raise ValueError("the aircraft definition has no <aerodynamics> section")
    for axis in aero.findall("axis"):
        scale = _AXIS_SCALE.get(axis.get("name", "").upper())
        if scale is None:
            continue
        for fn in axis.findall("function"):
            body = [c for c in fn if c.tag != "description"]
            if len(body) != 1:
                raise ValueError(f"aero function {fn.get('name')!r}: expected one operation")
            op = body[0]
            product = ET.Element("product")
            ET.SubElement(product, "property").text = scale
            fn.remove(op)
            product.append(op)
            fn.append(product)
    return ET.tostring(root, encoding="unicode")


def cache_root() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "sfe" / "jsbsim"


def model_root(model: str) -> Path:
    """A JSBSim root folder holding the scaled copy of `model` (built on first use)."""
    jsbsim = jsbsim_module()
    wheel = Path(jsbsim.get_default_root_dir())
    source = wheel / "aircraft" / model / f"{model}.xml"
    if not source.is_file():
        shipped = sorted(p.name for p in (wheel / "aircraft").iterdir() if (p / f"{p.name}.xml").is_file())
        raise ValueError(f"JSBSim has no aircraft {model!r} (shipped: {', '.join(shipped)})")
    root = cache_root() / jsbsim.__version__
    target = root / "aircraft" / model / f"{model}.xml"
    text = scaled_definition(source.read_text())
    if not target.is_file() or target.read_text() != text:
        target.parent.mkdir(parents=True, exist_ok=True)
        for other in source.parent.iterdir():  # init files, systems of the aircraft's own folder
            if other.name != source.name and not (target.parent / other.name).exists():
                try:
                    (shutil.copytree if other.is_dir() else shutil.copy)(other, target.parent / other.name)
                except FileExistsError:  # another process copied it meanwhile
                    pass
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(target)
    for folder in ("engine", "systems"):
        link = root / folder
        if not link.exists():
            try:
                link.symlink_to(wheel / folder, target_is_directory=True)
            except FileExistsError:  # another process linked it meanwhile
                pass
    return root


def new_fdm(model: str, dt_s: float):
    """A JSBSim FGFDMExec with the scaled `model` loaded, silent, stepping dt_s; scales at 1."""
    jsbsim = jsbsim_module()
    os.environ.setdefault("JSBSIM_DEBUG", "0")  # no banner
    fdm = jsbsim.FGFDMExec(str(model_root(model)))
    fdm.set_debug_level(0)
    if not fdm.load_model(model):
        raise ValueError(f"JSBSim could not load aircraft {model!r}")
    fdm.set_dt(dt_s)
    fdm[LIFT_SCALE] = 1.0
    fdm[DRAG_SCALE] = 1.0
    return fdm
