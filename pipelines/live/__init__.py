"""The live bus: :mod:`.replay` (a recording back onto a CAN bus, in real time) and
:mod:`.monitor` (shaft torque and speeds from a live bus: cycles, natural frequency, alarms)."""
