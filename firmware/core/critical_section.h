// Interrupt-masked section for state the control interrupt and the main loop share. On the Due
// the control tick runs in the SysTick handler and the host link in loop(); a command from the
// link (Board's BoardControl methods, status snapshots) takes this so the tick never sees it
// half applied. PRIMASK is saved and restored, so sections nest. Elsewhere (host builds, the
// SIL: one thread) it is empty.
#ifndef EDARM_CRITICAL_SECTION_H
#define EDARM_CRITICAL_SECTION_H

#include <stdint.h>

namespace edarm {

class CriticalSection {
public:
#if defined(__arm__) && defined(__thumb2__)
    CriticalSection() { __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask_) : : "memory"); }
    ~CriticalSection() { __asm__ volatile("msr primask, %0" : : "r"(primask_) : "memory"); }

private:
    uint32_t primask_;
#else
    CriticalSection() {}
    ~CriticalSection() {}
#endif
    CriticalSection(const CriticalSection &);
    CriticalSection &operator=(const CriticalSection &);
};

}   // namespace edarm
#endif
