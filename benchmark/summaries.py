"""How the bench writes a case's radius and a list of times, the same in every section."""

import math

from . import cases


def radius_key(radius):
    return "inf" if radius is None or math.isinf(radius) else f"{radius:g}"


def radius_json(radius):
    return None if radius is None or math.isinf(radius) else float(radius)


def ms_summary(values):
    return cases.summary(values)


def radius_label(radius):
    return "∞" if radius is None else f"{radius:g}"
