"""hil_sim: the ED-7220C board emulator (runs the firmware core's SIL library against a physical plant).

Importing the package registers the `sim://` URL scheme with pyserial (the handler module,
hil_sim.protocol_sim, loads on first use); see docs/emulator.md.
"""

try:
    import serial as _serial
except ImportError:  # pyserial is a dependency; without it only the plant is usable
    _serial = None
if _serial is not None and "hil_sim" not in _serial.protocol_handler_packages:
    _serial.protocol_handler_packages.append("hil_sim")
