// Cortex-M3 entry points for tests/firmware/bench_firmware_tick_m3.py (Unicorn counts the
// instructions of each call). Not firmware: a Board in static storage, inputs the script
// writes into memory, and a few scenarios (hold, PD, homing, telemetry, a host frame).
#include <new>

#include "../core/board.h"
#include "../core/lspb.h"

namespace {
alignas(edarm::Board) unsigned char g_storage[sizeof(edarm::Board)];
edarm::Board *g_board = 0;
edarm::BoardInputs g_in;
edarm::BoardOutputs g_out;
edarm::LspbProfile g_profile;
}

extern "C" {
uint8_t bench_line[256];
uint32_t bench_line_len;
volatile float bench_sink;

void bench_setup(void) {
    g_board = new (g_storage) edarm::Board(0x1234u, edarm::ResetCause::PowerOn);
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        g_in.encoder_count[j] = 1000 + 100 * j;
        g_in.encoder_illegal[j] = 0;
        g_in.current_a[j] = 0.3f;
        g_in.limit_switch[j] = false;
    }
    g_in.estop_input = false;
    g_in.host_connected = true;
    g_profile.plan(100.0f, 0.0f, 7100.0f, 1200.0f, 20000.0f);
}

// One control tick (what sysTickHook costs minus the HAL); TX is drained first, as loop() does.
void bench_tick(void) {
    uint8_t b;
    while (g_board->txRing().pop(b)) {
    }
    // The encoders move a little every tick so the observer and supervisor do real work.
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_in.encoder_count[j] += (g_in.encoder_count[j] & 1) ? 1 : -1;
    g_board->tick(g_in, g_out);
}

// Queue a host line into the RX ring (the next bench_tick parses it).
void bench_feed(void) { g_board->rxRing().pushSome(bench_line, bench_line_len); }

void bench_pd_all(void) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_board->setController(j, edarm::ControllerKind::Pd);
}
void bench_adrc_all(void) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_board->setController(j, edarm::ControllerKind::Adrc);
}
void bench_home_all(void) { g_board->home(0x3F); }

// Six LSPB samples: what profiled motion adds to a tick on top of holding.
void bench_lspb_six(void) {
    float p, v;
    for (int j = 0; j < 6; ++j) {
        g_profile.sample(1.234f + 0.001f * static_cast<float>(j), p, v);
        bench_sink = p + v;
    }
}

void bench_entry(void) {   // keeps every entry point in the image
    bench_setup();
    bench_feed();
    bench_tick();
    bench_pd_all();
    bench_adrc_all();
    bench_home_all();
    bench_lspb_six();
}
}
