// Tiny bare-metal entry for `make arm`: links the whole core (board, protocol, controller)
// into an image so its flash / RAM size and its symbols can be checked. It is not the
// firmware (that is edarm_due/); the Board is constructed in static storage without
// relying on static constructors, and inputs are volatile so nothing is optimised away.
#include <new>

#include "../core/board.h"

namespace {
alignas(edarm::Board) unsigned char g_board_storage[sizeof(edarm::Board)];
volatile int32_t g_encoder[edarm::kMaxJoints];
volatile int32_t g_current[edarm::kMaxJoints];   // mA
volatile uint8_t g_switches;
volatile float g_duty_sink;
}   // namespace

extern "C" void edarm_reset(void) {
    edarm::Board *board = new (g_board_storage) edarm::Board(0x12345678u, edarm::ResetCause::PowerOn);
    edarm::BoardInputs in;
    edarm::BoardOutputs out;
    for (;;) {
        for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
            in.encoder_count[j] = g_encoder[j];
            in.encoder_illegal[j] = 0;
            in.current_ma[j] = g_current[j];
            in.limit_switch[j] = (g_switches >> j) & 1u;
        }
        in.estop_input = false;
        in.host_connected = true;
        uint8_t b;
        while (board->txRing().pop(b)) {}
        board->tick(in, out);
        for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_duty_sink = out.bridge[j].duty();
    }
}
