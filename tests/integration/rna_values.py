"""Values of RNA properties other than their defaults, for tests derived from the properties
(a helper module the tests share): a new property gets a value without a line of test."""

from __future__ import annotations


def settable(prop) -> bool:
    """A property a user sets: not read-only, hidden, a pointer or a collection."""
    return not prop.is_readonly and not prop.is_hidden and prop.type in ("BOOLEAN", "INT", "FLOAT", "ENUM", "STRING")


def other_value(prop, current=None):
    """A valid value of ``prop`` other than ``current`` (by default its default)."""
    length = getattr(prop, "array_length", 0)
    if length:
        now = tuple(prop.default_array) if current is None else tuple(current)
        if prop.type == "BOOLEAN":
            return tuple(not v for v in now)
        low = prop.hard_min if prop.type == "INT" else max(prop.hard_min, prop.soft_min)
        return tuple(v // 2 if prop.type == "INT" and v else (v * 0.5 if v else low + 0.25) for v in now) \
            if any(now) else tuple(low + (1 if prop.type == "INT" else 0.25) for _ in now)
    now = (set(prop.default_flag) if prop.type == "ENUM" and prop.is_enum_flag else prop.default) \
        if current is None else current
    if prop.type == "BOOLEAN":
        return not now
    if prop.type == "ENUM":
        items = [i.identifier for i in prop.enum_items]
        if prop.is_enum_flag:
            return {items[-1]} if set(now) != {items[-1]} else {items[0]}
        return next(i for i in items if i != now)
    if prop.type == "INT":
        return now + 1 if now + 1 <= min(prop.soft_max, prop.hard_max) else now - 1
    if prop.type == "FLOAT":
        return now + 0.25 if now + 0.25 <= min(prop.soft_max, prop.hard_max) else now / 2
    if prop.type == "STRING":
        return "Another"
    raise AssertionError(f"no other value for a {prop.type} property")
