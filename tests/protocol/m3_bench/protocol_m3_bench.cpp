// Bare-metal Cortex-M3 harness for bench_protocol_m3.py (not firmware, not a host test):
// the firmware's Protocol against a minimal board, built with the firmware's own flags so
// the instructions counted are the ones the Due would run. The Python runner calls the
// extern "C" functions one by one under an instruction-counting CPU emulator.
#include <new>
#include <stdint.h>
#include <string.h>

#include "protocol.h"

using namespace edarm;

namespace {

const char *const kNames[kMaxJoints] = {"base", "shoulder", "elbow", "wrist_pitch", "wrist_roll", "gripper"};

// Accepts everything and reports a plausible, busy status (all joints moving, 4-5 digit
// counts) so formatting costs what it costs in service.
class BenchBoard : public BoardControl {
public:
    ErrorCode moveTo(uint8_t, const int32_t[kMaxJoints]) { return ErrorCode::Ok; }
    ErrorCode stepTo(uint8_t, const int32_t[kMaxJoints]) { return ErrorCode::Ok; }
    ErrorCode setController(uint8_t, ControllerKind) { return ErrorCode::Ok; }
    ErrorCode setPdGains(uint8_t, float, float) { return ErrorCode::Ok; }
    ErrorCode home(uint8_t) { return ErrorCode::Ok; }
    ErrorCode queuePush(uint8_t, const int32_t[kMaxJoints], uint16_t) { return ErrorCode::Ok; }
    ErrorCode queueClear() { return ErrorCode::Ok; }
    ErrorCode stop() { return ErrorCode::Ok; }
    void estop() {}
    ErrorCode clear() { return ErrorCode::Ok; }
    void hostActivity() {}
    // The snapshot is built once (its float work is the board's cost, not the protocol's).
    void prepare() {
        st.faults = 0;
        st.overruns = 0;
        st.queue_free = 40;
        st.queue_waiting = 24;   // of 64
        st.queue_applied = 123456;
        st.frames_applied = 234567;
        for (uint8_t j = 0; j < kMaxJoints; ++j) {
            JointStatus &s = st.joint[j];
            s.position = 12345 - 1000 * j;
            s.target = 12500 - 1000 * j;
            s.reference = 12400.5f - 1000.0f * j;
            s.drive = -0.4375f;
            s.current_a = 0.82f;
            s.faults = 0;
            s.flags = kFlagHomed | kFlagMoving;
            s.controller = ControllerKind::Adrc;
            s.homing = HomingState::Homed;
        }
    }
    void status(BoardStatus &out) const {
        out = st;
        out.tick = tick;
    }
    uint8_t jointCount() const { return kMaxJoints; }
    const char *jointName(uint8_t j) const { return kNames[j]; }
    uint32_t tick;
    BoardStatus st;
};

class DiscardSink : public ByteSink {
public:
    size_t space() const { return 4096; }
    bool write(const uint8_t *, size_t len) {
        written += len;
        return true;
    }
    volatile uint32_t written;
};

alignas(BenchBoard) unsigned char g_board_mem[sizeof(BenchBoard)];
alignas(DiscardSink) unsigned char g_sink_mem[sizeof(DiscardSink)];
alignas(Protocol) unsigned char g_proto_mem[sizeof(Protocol)];
BoardInfo g_info;
BenchBoard *g_board;
Protocol *g_proto;

}   // namespace

extern "C" {

// Line to feed, written by the runner before calling bench_feed.
char bench_line[256];
volatile uint32_t bench_line_len;

void bench_setup(void) {
    g_info.firmware_version = "0.1.0";
    g_info.config_hash = "0d6f646c";
    g_info.boot_id = 0x3A1F0C22u;
    g_info.reset_cause = ResetCause::PowerOn;
    g_info.sample_period_us = 1000;
    g_info.telemetry_max_hz = 200;
    g_info.queue_capacity = 64;
    for (uint8_t j = 0; j < kMaxJoints; ++j) {
        g_info.soft_min[j] = 0;
        g_info.soft_max[j] = 15000;
    }
    g_board = new (g_board_mem) BenchBoard();
    g_board->tick = 0;
    g_board->prepare();
    DiscardSink *sink = new (g_sink_mem) DiscardSink();
    g_proto = new (g_proto_mem) Protocol(*g_board, g_info, *sink);
}

void bench_feed(void) {
    for (uint32_t i = 0; i < bench_line_len; ++i) g_proto->receive(static_cast<uint8_t>(bench_line[i]));
}

void bench_tick(void) {
    ++g_board->tick;
    g_proto->tick(g_board->tick);
}

// Entry point so the image links; the runner never starts here.
void bench_entry(void) {
    bench_setup();
    for (;;) {
        bench_feed();
        bench_tick();
    }
}

}   // extern "C"
