// Firmware version reported in hello. Kept equal to the project version in pyproject.toml
// (tests/firmware checks it), so one release number names host and firmware together.
#ifndef EDARM_FIRMWARE_VERSION_H
#define EDARM_FIRMWARE_VERSION_H
#define EDARM_FIRMWARE_VERSION "0.1.0"
#endif
