// Entry points of the Due firmware, called from edarm_due.ino.
#ifndef EDARM_RUNTIME_H
#define EDARM_RUNTIME_H

namespace edarm {
void runtimeSetup();   // hardware, board, then the 1 kHz tick starts
void runtimeLoop();    // moves bytes between SerialUSB and the board's rings
}   // namespace edarm
#endif
