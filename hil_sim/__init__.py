"""hil_sim: the ED-7220C board emulator (runs the firmware core's SIL library against a physical plant)."""
