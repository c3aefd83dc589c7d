"""Small case builders shared by the tests."""

from distsph.config import config_from_dict


def tank(**over):
    """A coarse still-water tank; keyword sections override (e.g. time={"end": 0.1})."""
    raw = {
        "case": {"name": "tank"},
        "domain": {"length": 0.3, "height": 0.3, "n_y": 1},
        "resolution": {"delta": 0.02},
        "time": {"end": 0.05},
        "output": {"interval": 0.0, "sample_interval": 0.0},
        "fluid": [{"x": [0.0, 0.3], "z": [0.0, 0.103]}],
    }
    for key, value in over.items():
        if isinstance(value, dict):
            raw.setdefault(key, {}).update(value)
        else:
            raw[key] = value
    return config_from_dict(raw)


def dam_break(**over):
    """A short coarse dam break: ambient water and a taller column at the right end."""
    base = {
        "case": {"name": "dam"},
        "domain": {"length": 0.8, "height": 0.35},
        "fluid": [{"x": [0.0, 0.67], "z": [0.0, 0.103]}, {"x": [0.67, 0.8], "z": [0.0, 0.24]}],
    }
    base.update(over)
    return tank(**base)
