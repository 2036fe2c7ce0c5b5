"""sensor=realsense without pyrealsense2 installed: still registered, and selecting it
says which extra to install (runs whether or not the SDK is installed here)."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Any

import pytest

from dough_framework.errors import HardwareError
from dough_framework.plugin_manager import DoughPluginManager


def test_without_the_sdk_the_sensor_is_registered_and_explains(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    name = "dough_framework.plugins.sensors.realsense"
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # what a missing extra looks like
    monkeypatch.delitem(sys.modules, name)
    module = importlib.import_module(name)
    registered: dict[str, Any] = {}
    module.dough_register_sensors(register=lambda n, f, **kw: registered.setdefault(n, f))
    assert "realsense" in registered
    with pytest.raises(HardwareError) as info:
        ctx = DoughPluginManager().context({}, 0, Path("."))
        registered["realsense"](module.RealsenseParams(), ctx)
    message = str(info.value)
    assert message.startswith(
        "sensor=realsense needs pyrealsense2: pip install 'dough-framework[realsense]'"
    )
    assert "\n" not in message
