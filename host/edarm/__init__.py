"""edarm: host library and CLI for the ED-7220C retrofit controller (Arduino Due + L298)."""

__version__ = "0.1.0"
