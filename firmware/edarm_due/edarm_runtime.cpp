// Runtime of the Due firmware: control tick, watchdog, byte pump.
//
// The control tick runs in sysTickHook(), called by the core's 1 ms SysTick handler: no
// timer is used up (TC0 and TC2 are the two quadrature decoders, TC1 stays free) and the
// period is the core's own 1 kHz. Priorities (DueHal::begin): encoder pin interrupts above
// the tick, the tick above USB (whose handler can spin inside EP0 transfers). A TC
// interrupt would give the same period but cost a timer; if the tick ever overran, the
// DWT cycle count or the SysTick pending bit shows it (status `ovr`).
//
// loop() moves bytes (SerialUSB -> RX ring, TX ring -> SerialUSB when a host has the port
// open) and runs the host link (Board::serviceHost: parsing, replies, telemetry); the tick
// runs the control path only (Board::controlTick).
#include <new>

#include <Arduino.h>

#include "due_hal.h"
#include "edarm_pins.h"
#include "edarm_runtime.h"

namespace {

alignas(edarm::Board) unsigned char g_board_storage[sizeof(edarm::Board)];
edarm::Board *g_board = 0;
edarm::DueHal g_hal;
volatile bool g_ready = false;
volatile bool g_host_connected = false;
uint32_t g_cycles_per_tick = 84000000u / edarm::gains::kSampleRateHz;   // set from SystemCoreClock in setup()

}   // namespace

// main() calls this before init(); the core's default would disable the watchdog for good.
void watchdogSetup(void) { watchdogEnable(edarm::pins::kHardwareWatchdogMs); }

// main() calls this right after init() (the core's weak default is empty): the earliest
// point to open every bridge and take D53 back from CANTX1, before USB attach and setup().
void initVariant() { edarm::DueHal::secureOutputs(); }

// Faults: open every bridge first (EN low through the PWM output override, IN1 = IN2 = 0),
// then wait for the watchdog (the reset is reported as reset=watchdog). The core's
// defaults are a bare halt loop that leaves the last duty on the bridges.
extern "C" {
static void stopAndWaitForWatchdog() {
    edarm::DueHal::emergencyStop();
    for (;;) {}
}
void HardFault_Handler(void) { stopAndWaitForWatchdog(); }
void MemManage_Handler(void) { stopAndWaitForWatchdog(); }
void BusFault_Handler(void) { stopAndWaitForWatchdog(); }
void UsageFault_Handler(void) { stopAndWaitForWatchdog(); }
void NMI_Handler(void) { stopAndWaitForWatchdog(); }
// newlib's assert() handler links fiprintf and the heap; anything in the image that still
// asserts stops the bridges instead.
void __assert_func(const char *, int, const char *, const char *) { stopAndWaitForWatchdog(); }
}

// 1 kHz control tick. Returns 0 so the core keeps millis()/delay() running.
extern "C" int sysTickHook(void) {
    if (!g_ready) return 0;
    const uint32_t start = edarm::DueHal::cycles();
    edarm::BoardInputs in;
    edarm::BoardOutputs out;
    g_hal.read(in, g_host_connected);
    g_board->controlTick(in, out);
    g_hal.write(out);
    watchdogReset();   // only a tick that completes feeds the watchdog
    const uint32_t used = edarm::DueHal::cycles() - start;
    if (used > g_cycles_per_tick || (SCB->ICSR & SCB_ICSR_PENDSTSET_Msk)) g_board->noteOverrun();
    return 0;
}

void edarm::runtimeSetup() {
    g_hal.begin();   // bridges coast first
    g_cycles_per_tick = SystemCoreClock / edarm::gains::kSampleRateHz;
    g_board = new (g_board_storage) edarm::Board(edarm::DueHal::bootId(), edarm::DueHal::resetCause());
    SerialUSB.begin(0);   // baud is ignored on the native port
    watchdogReset();
    g_ready = true;
}

void edarm::runtimeLoop() {
    edarm::RxRing &rx = g_board->rxRing();
    edarm::TxRing &tx = g_board->txRing();

    // Host presence = DTR *and* a configured device. dtr() does not block (operator bool()
    // would delay 10 ms), but it only changes with SET_CONTROL_LINE_STATE: it stays set
    // through an unplug or a bus reset. USBDevice.configured() drops on the bus reset, so a
    // reset is a disconnect and the next configured+DTR is a new host (hello first).
    const bool link = SerialUSB.dtr() && USBDevice.configured();
    if (link && !g_host_connected) {
        // Drop whatever was queued for a previous host, atomically with the flag, so the
        // tick that sees the connection (and queues hello) starts from an empty ring.
        noInterrupts();
        tx.discard();
        g_host_connected = true;
        interrupts();
    } else if (!link && g_host_connected) {
        g_host_connected = false;
    }

    // RX: only what fits; the rest waits in the core's 512-byte CDC buffer (back-pressure).
    size_t room = rx.space();
    while (room > 0 && SerialUSB.available() > 0) {
        const int c = SerialUSB.read();
        if (c < 0) break;
        rx.push(static_cast<uint8_t>(c));
        --room;
    }

    g_board->serviceHost(g_host_connected);   // one host line at most, then due telemetry

    // TX: nothing is sent while no host listens. availableForWrite() is a constant 511 on
    // this core and write() waits without a timeout for a free IN bank, so the glue asks
    // the endpoint itself: one packet of <= 64 bytes (a full-speed packet) only when a bank
    // is free (TXINI). A host that stops reading then stalls the TX ring, never loop().
    if (!g_host_connected) {
        tx.discard();
        return;
    }
    if (!(UOTGHS->UOTGHS_DEVEPTISR[CDC_TX] & UOTGHS_DEVEPTISR_TXINI)) return;
    uint8_t chunk[64];
    const size_t n = tx.popSome(chunk, sizeof chunk);
    if (n > 0) SerialUSB.write(chunk, n);
}
