"""The motor law of a module's two servos (ours; docs/model.md): a DC motor driven by the CPG's voltage,
``torque = stall_torque (u - omega / no_load_speed)`` with ``u`` in [-ctrl_limit, ctrl_limit]. MuJoCo
writes it as a general actuator: the gain on ``u`` is the stall torque, the affine bias on the joint's
velocity is ``-stall_torque / no_load_speed``. The MJCF and the perturbed worlds both take it from here."""

from __future__ import annotations

import numpy as np

GAIN, BIAS_VELOCITY = 0, 2  # where the law sits in an actuator's gainprm and biasprm


def actuator(stall_torque: float, no_load_speed: float) -> tuple[float, float]:
    """(gain on the voltage, bias on the joint velocity) of the law."""
    return stall_torque, -stall_torque / no_load_speed


def perturbed(gainprm, biasprm, stall, speed, xp=np):
    """An actuator's (gainprm, biasprm) with its stall torque scaled by ``stall`` and its no-load speed
    by ``speed``: the gain by ``stall``, the velocity bias by ``stall / speed``."""
    gain = gainprm * xp.where(xp.arange(gainprm.shape[-1]) == GAIN, stall, 1.0)
    return gain, biasprm * xp.where(xp.arange(biasprm.shape[-1]) == BIAS_VELOCITY, stall / speed, 1.0)
