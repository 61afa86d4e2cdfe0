"""Two MJCF documents compared for what matters to the model, not for their bytes.

The scene's numbers are computed (tessellated curves, decompositions, DH frames) and written with
9 significant digits (:func:`sim.scene._fmt`). On another CPU or libm the same computation can
differ in the last bit of a double, and where that bit sits on a rounding boundary the 9th printed
digit moves by one. So two scenes are "the same model" when their element trees match exactly
(tags, attribute names, the non-numeric words) and every number agrees to within
:data:`DIGIT_TOLERANCE` units of its 9th significant digit, or within :data:`ABSOLUTE_FLOOR` of
zero (a ``sin(pi)`` written as ``1.2e-16`` on one machine may be ``0`` on another). A real change
is far outside that: a link 1 µm longer moves a 0.33 m position by 3e-6 relative, against the
tolerance's 1.5e-8 at most.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

#: the significant digits the scene writes its numbers with
SIGNIFICANT_DIGITS = 9
#: how many units of the last written digit two numbers may differ by (one from a rounding
#: boundary crossed by a last-bit difference, half more for a reference written at another precision)
DIGIT_TOLERANCE = 1.5
#: numbers this close to each other are equal whatever their digits (m, rad, kg: nothing physical)
ABSOLUTE_FLOOR = 1e-15

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def numbers_agree(a: float, b: float, digits: int = SIGNIFICANT_DIGITS) -> bool:
    """Whether ``a`` and ``b`` are the same number written with ``digits`` significant digits,
    up to a last-bit difference in what was computed."""
    d = abs(a - b)
    if d <= ABSOLUTE_FLOOR:
        return True
    scale = max(abs(a), abs(b))
    unit = 10.0 ** (math.floor(math.log10(scale)) - (digits - 1))
    return d <= DIGIT_TOLERANCE * unit


def _label(el: ET.Element) -> str:
    name = el.get("name")
    return f"{el.tag}[{name}]" if name else el.tag


def _compare_words(path: str, what: str, expected: str, actual: str, digits: int, out: list[str]) -> None:
    ew, aw = expected.split(), actual.split()
    if len(ew) != len(aw):
        out.append(f"{path} {what}: {len(aw)} value(s), expected {len(ew)}")
        return
    for i, (e, a) in enumerate(zip(ew, aw)):
        if _NUMBER.match(e) and _NUMBER.match(a):
            if not numbers_agree(float(e), float(a), digits):
                out.append(f"{path} {what}[{i}]: {a}, expected {e}")
                return
        elif e != a:
            out.append(f"{path} {what}[{i}]: {a!r}, expected {e!r}")
            return


def _compare(path: str, e: ET.Element, a: ET.Element, digits: int, out: list[str]) -> None:
    if e.tag != a.tag:
        out.append(f"{path}: element <{a.tag}>, expected <{e.tag}>")
        return
    if set(e.attrib) != set(a.attrib):
        missing, extra = sorted(set(e.attrib) - set(a.attrib)), sorted(set(a.attrib) - set(e.attrib))
        out.append(f"{path}: attributes differ (missing {missing}, extra {extra})")
    for key in sorted(set(e.attrib) & set(a.attrib)):
        _compare_words(path, key, e.attrib[key], a.attrib[key], digits, out)
    _compare_words(path, "text", e.text or "", a.text or "", digits, out)
    ec, ac = list(e), list(a)
    if [c.tag for c in ec] != [c.tag for c in ac]:
        out.append(f"{path}: children {[_label(c) for c in ac]}, expected {[_label(c) for c in ec]}")
        return
    for i, (ce, ca) in enumerate(zip(ec, ac)):
        _compare(f"{path}/{_label(ce)}#{i}", ce, ca, digits, out)


def mjcf_differences(expected: str, actual: str, digits: int = SIGNIFICANT_DIGITS) -> list[str]:
    """What differs between two MJCF texts as models: one line per difference (the element's path,
    the attribute and both values), empty when they are the same model (see the module's text)."""
    out: list[str] = []
    e, a = ET.fromstring(expected), ET.fromstring(actual)
    _compare(_label(e), e, a, digits, out)
    return out
