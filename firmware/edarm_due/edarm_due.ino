// edarm firmware for the Arduino Due (native USB port, SerialUSB). The sketch only hands
// over to edarm_runtime.cpp: hooks with C linkage (sysTickHook) and the watchdog setup
// live in a .cpp file, out of reach of the Arduino builder's prototype generation.
#include "edarm_runtime.h"

void setup() { edarm::runtimeSetup(); }

void loop() { edarm::runtimeLoop(); }
