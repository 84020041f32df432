// Reports (docs/protocol.md sections 5, 7, 8): the hello and status bodies, periodic
// telemetry, and the fault / event lines derived from the board's state every tick.
#include "protocol.h"

#include "protocol_wire.h"

namespace edarm {

using wire::kCrcSuffix;

namespace {

const uint8_t kMaxTextField = 64;   // longest firmware version / config hash printed in hello

// Worst case of every line the board writes, so that none is ever cut:
//   status reply "ok 65535 " + 13 board fields (names + 10-digit values)        = 209
//   per joint " name:" + 3 x int32 + drive "-9.999" + current "-99.99" + controller,
//   "approaching", 2 x 4 hex digits and 8 commas                                  = 19 + kMaxJointName + ... = 94
//   "*" + 8 CRC digits + "\n"                                                       = 10
static const uint16_t kWorstJoint = 1 + kMaxJointName + 1 + 3 * 11 + 6 + 6 + 4 + 11 + 4 + 4 + 8;
static const uint16_t kWorstStatus = 209 + kMaxJoints * kWorstJoint + kCrcSuffix;
static_assert(kWorstStatus <= kMaxBoardLine, "kMaxBoardLine must hold the longest status line");
// The longest reply to a state-changing command, "err 65535 E_RANGE joint=" + name +
// " min=-2147483648 max=-2147483648" + CRC suffix, is kept whole for a retransmission.
static_assert(24 + kMaxJointName + 32 + kCrcSuffix <= kMaxStoredReply,
              "kMaxStoredReply must hold the longest E_RANGE reply");
static_assert(12 + 4 + 64 + 8 + 14 + 15 + 8 + 64 + 21 + 11 + 12 + 9 + 7 + kMaxJoints * (kMaxJointName + 1) + 15 +
                      kCrcSuffix <=
                  kMaxBoardLine,
              "kMaxBoardLine must hold the longest hello");

// A fault bit's wire name, BIT<n> for a bit the schema does not name.
void faultName(const char *const names[16], uint8_t bit, wire::LineWriter &w) {
    if (bit < 16 && names[bit]) {
        w.str(names[bit]);
    } else {
        w.str("BIT");
        w.u32(bit);
    }
}

}   // namespace

void Protocol::writeHello(uint16_t seq, LineWriter &w, const char *nonce) {
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    w.reset();
    w.str("hello ");
    w.seq(seq);
    w.str(" fw=");
    w.str(info_.firmware_version, kMaxTextField);
    w.str(" proto=");
    w.u32(kProtocolVersion);
    w.str(" boot=");
    w.hex(info_.boot_id, 8);
    w.str(" reset=");
    w.str(resetCauseName(info_.reset_cause));
    w.str(" config=");
    w.str(info_.config_hash, kMaxTextField);
    w.str(" period_us=");
    w.u32(info_.sample_period_us);
    w.str(" tmax=");
    w.u32(info_.telemetry_max_hz);
    w.str(" queue=");
    w.u32(info_.queue_capacity);
    w.str(" joints=");
    w.u32(n);
    w.str(" names=");
    for (uint8_t j = 0; j < n; ++j) {
        if (j) w.ch(',');
        w.str(board_.jointName(j), kMaxJointName);
    }
    if (nonce) {
        w.str(" nonce=");
        w.str(nonce, kNonceDigits);
    }
}

void Protocol::writeStatusBody(LineWriter &w) {
    board_.status(status_);
    const BoardStatus &s = status_;
    // Board keys, then the link's own counters, in the schema's order (StatusKey).
    uint32_t v[static_cast<unsigned>(StatusKey::Count_)];
    v[static_cast<unsigned>(StatusKey::Tick)] = s.tick;
    v[static_cast<unsigned>(StatusKey::BoardFaults)] = s.faults;
    v[static_cast<unsigned>(StatusKey::Overruns)] = s.overruns;
    v[static_cast<unsigned>(StatusKey::QueueFree)] = s.queue_free;
    v[static_cast<unsigned>(StatusKey::QueueWaiting)] = s.queue_waiting;
    v[static_cast<unsigned>(StatusKey::QueueApplied)] = s.queue_applied;
    v[static_cast<unsigned>(StatusKey::FramesApplied)] = s.frames_applied;
    v[static_cast<unsigned>(StatusKey::CrcErrors)] = counters_.crc_errors;
    v[static_cast<unsigned>(StatusKey::SeqErrors)] = counters_.seq_errors;
    v[static_cast<unsigned>(StatusKey::Duplicates)] = counters_.duplicates;
    v[static_cast<unsigned>(StatusKey::TooLong)] = counters_.too_long;
    v[static_cast<unsigned>(StatusKey::ReplyDrops)] = counters_.reply_drops;
    v[static_cast<unsigned>(StatusKey::TelemetrySkipped)] = counters_.telemetry_skipped;
    for (uint8_t k = 0; k < static_cast<uint8_t>(StatusKey::Count_); ++k) {
        w.str(tables::kStatusKeys[k].text);
        if (tables::kStatusKeys[k].hex) w.hex(v[k], 1);
        else w.u32(v[k]);
    }
    static_assert(kJointFieldCount == 9, "the joint group below writes 9 fields");
    uint8_t n = board_.jointCount();
    for (uint8_t j = 0; j < n && j < kMaxJoints; ++j) {
        const JointStatus &js = s.joint[j];
        w.ch(' ');
        w.str(board_.jointName(j), kMaxJointName);
        w.ch(':');
        w.i32(js.position);
        w.ch(',');
        w.i32(js.target);
        w.ch(',');
        w.fixed(js.reference, 0);
        w.ch(',');
        w.fixed(js.drive, 3, 9999u);   // -1..1 by construction; clamped at 9.999
        w.ch(',');
        w.fixed(js.current_a, 2, 9999u);   // clamped at 99.99 A (an L298 trips far below)
        w.ch(',');
        w.str(controllerName(js.controller));
        w.ch(',');
        w.str(homingStateName(js.homing));
        w.ch(',');
        w.hex(js.faults, 1);
        w.ch(',');
        w.hex(js.flags, 1);
    }
}

uint32_t Protocol::ticksPerSecond() const { return info_.sample_period_us ? 1000000u / info_.sample_period_us : 1000u; }

void Protocol::tick(uint32_t now_tick) {
    uint32_t elapsed = ticked_ ? now_tick - last_tick_ : 1u;
    ticked_ = true;
    last_tick_ = now_tick;
    flushHello();
    // fault / event lines: only when a command ran, a line is still waiting for room, or the
    // board says something it reports on changed (read before the snapshot: a change after it
    // moves the epoch again and is looked at next tick).
    const uint32_t epoch = board_.reportEpoch();
    if (async_due_ || epoch == 0 || epoch != seen_epoch_) {
        seen_epoch_ = epoch;
        board_.status(status_);
        async_due_ = !emitAsync();
    }
    if (telemetry_hz_ == 0) return;
    uint32_t tps = ticksPerSecond();
    if (elapsed > tps) elapsed = tps;   // a long gap gives one line, not a burst
    telemetry_acc_ += static_cast<uint32_t>(telemetry_hz_) * elapsed;
    if (telemetry_acc_ < tps) return;
    telemetry_acc_ -= tps;
    if (telemetry_acc_ >= tps) telemetry_acc_ = 0;
    LineWriter w;
    if (telemetry_compact_) {
        writeCompactTelemetry(w);
    } else {
        w.str("t ");
        writeStatusBody(w);
    }
    if (sendLine(w, false, kMaxBoardLine)) ++counters_.telemetry_sent;
    else ++counters_.telemetry_skipped;
}

namespace {

void put16(uint8_t *p, uint32_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}

void put32(uint8_t *p, uint32_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
    p[2] = static_cast<uint8_t>(v >> 16);
    p[3] = static_cast<uint8_t>(v >> 24);
}

// round(v) half away from zero, saturated to [lo, hi], NaN -> 0: from the float's bits with
// integer operations (on the Cortex-M3 a soft-float compare, add and conversion cost far more).
int32_t roundSaturated(float v, int32_t lo, int32_t hi) {
    uint32_t bits;
    const unsigned char *src = reinterpret_cast<const unsigned char *>(&v);
    unsigned char *dst = reinterpret_cast<unsigned char *>(&bits);
    for (unsigned i = 0; i < sizeof bits; ++i) dst[i] = src[i];
    const uint32_t abs_bits = bits & 0x7FFFFFFFu;
    if (abs_bits > 0x7F800000u) return 0;   // NaN
    const int32_t exp = static_cast<int32_t>(abs_bits >> 23) - 127;
    uint32_t mag;
    if (exp < -1) {
        mag = 0;   // |v| < 0.5
    } else if (exp >= 31) {
        mag = 0x80000000u;   // beyond every int32 (inf too)
    } else {
        const uint32_t m = (abs_bits & 0x7FFFFFu) | 0x800000u;   // |v| = m x 2^(exp - 23)
        mag = exp >= 23 ? m << (exp - 23) : ((m >> (22 - exp)) + 1u) >> 1;
    }
    const bool neg = (bits >> 31) != 0;
    const int64_t r = neg ? -static_cast<int64_t>(mag) : static_cast<int64_t>(mag);
    return r < lo ? lo : (r > hi ? hi : static_cast<int32_t>(r));
}

int16_t scaled16(float v, float scale) { return static_cast<int16_t>(roundSaturated(v * scale, -32768, 32767)); }

int32_t roundCounts(float v) { return roundSaturated(v, -2147483647 - 1, 2147483647); }

}   // namespace

// A `T` line (docs/protocol.md section 7, "Compact telemetry"): the schema's record, packed
// little-endian, base64. No number formatting: integer stores, then 4 characters per 3 bytes.
void Protocol::writeCompactTelemetry(LineWriter &w) {
    board_.status(status_);
    const BoardStatus &s = status_;
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    uint8_t rec[kCompactHeaderBytes + kMaxJoints * kCompactJointBytes];
    static_assert(kCompactHeaderJoints + 1 == kCompactHeaderBytes && kCompactJointState + 1 == kCompactJointBytes,
                  "the writer below fills every byte of the schema's record");
    put32(rec + kCompactHeaderTick, s.tick);
    put16(rec + kCompactHeaderBoardFaults, s.faults);
    put16(rec + kCompactHeaderOverruns, s.overruns);
    put16(rec + kCompactHeaderTelemetrySkipped, counters_.telemetry_skipped);
    rec[kCompactHeaderQueueWaiting] = static_cast<uint8_t>(s.queue_waiting > 255u ? 255u : s.queue_waiting);
    rec[kCompactHeaderJoints] = n;
    for (uint8_t j = 0; j < n; ++j) {
        const JointStatus &js = s.joint[j];
        uint8_t *g = rec + kCompactHeaderBytes + j * kCompactJointBytes;
        put32(g + kCompactJointPosition, static_cast<uint32_t>(js.position));
        put32(g + kCompactJointReference, static_cast<uint32_t>(roundCounts(js.reference)));
        put16(g + kCompactJointDrive, static_cast<uint16_t>(scaled16(js.drive, kCompactJointDriveScale)));
        put16(g + kCompactJointCurrent, static_cast<uint16_t>(scaled16(js.current_a, kCompactJointCurrentScale)));
        put16(g + kCompactJointFaults, js.faults);
        g[kCompactJointFlags] = static_cast<uint8_t>(js.flags);
        g[kCompactJointState] =
            static_cast<uint8_t>(static_cast<uint8_t>(js.controller) | (static_cast<uint8_t>(js.homing) << 3));
    }
    w.str("T ");
    w.base64(rec, static_cast<uint16_t>(kCompactHeaderBytes + n * kCompactJointBytes));
}

// fault / event lines from the difference between the board's state and what was last
// reported. A line that does not fit now is retried next tick (the state is not updated).
bool Protocol::emitAsync() {
    const BoardStatus &s = status_;
    LineWriter w;
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    if (!async_synced_) {
        // Homing and motion state at boot are in hello / status, not news. Latched faults
        // are reported (reported_*_faults_ start at 0).
        async_synced_ = true;
        for (uint8_t j = 0; j < n; ++j) {
            reported_homing_[j] = static_cast<uint8_t>(s.joint[j].homing);
            if (s.joint[j].flags & kFlagMoving) reported_moving_ = static_cast<uint8_t>(reported_moving_ | (1u << j));
        }
    }

    // Bit loops only when something changed: this runs every tick.
    for (uint8_t bit = 0; s.faults != reported_board_faults_ && bit < 16; ++bit) {
        uint16_t m = static_cast<uint16_t>(1u << bit);
        bool now = (s.faults & m) != 0, was = (reported_board_faults_ & m) != 0;
        if (now == was) continue;
        w.reset();
        if (m == kBoardFaultHostTimeout) {
            w.str(now ? "event watchdog hold" : "event watchdog resume");
        } else if (now) {
            w.str("fault board ");
            faultName(tables::kBoardFaultNames, bit, w);
        } else {
            reported_board_faults_ = static_cast<uint16_t>(reported_board_faults_ & ~m);   // cleared: silent
            continue;
        }
        if (!sendLine(w, false, kMaxBoardLine)) return false;
        reported_board_faults_ =
            static_cast<uint16_t>(now ? (reported_board_faults_ | m) : (reported_board_faults_ & ~m));
    }
    for (uint8_t j = 0; j < n; ++j) {
        const JointStatus &js = s.joint[j];
        reported_joint_faults_[j] = static_cast<uint16_t>(reported_joint_faults_[j] & js.faults);
        for (uint8_t bit = 0; (js.faults & ~reported_joint_faults_[j]) && bit < 16; ++bit) {
            uint16_t m = static_cast<uint16_t>(1u << bit);
            if (!(js.faults & m) || (reported_joint_faults_[j] & m)) continue;
            w.reset();
            w.str("fault ");
            w.str(board_.jointName(j), kMaxJointName);
            w.ch(' ');
            faultName(tables::kJointFaultNames, bit, w);
            if (!sendLine(w, false, kMaxBoardLine)) return false;
            reported_joint_faults_[j] = static_cast<uint16_t>(reported_joint_faults_[j] | m);
        }
        uint8_t homing = static_cast<uint8_t>(js.homing);
        if (homing != reported_homing_[j]) {
            if (js.homing == HomingState::Homed || js.homing == HomingState::Failed) {
                w.reset();
                w.str("event home ");
                w.str(board_.jointName(j), kMaxJointName);
                w.str(js.homing == HomingState::Homed ? " done" : " failed");
                if (!sendLine(w, false, kMaxBoardLine)) return false;
            }
            reported_homing_[j] = homing;
        }
        uint8_t bitj = static_cast<uint8_t>(1u << j);
        bool moving = (js.flags & kFlagMoving) != 0;
        if (moving) {
            reported_moving_ = static_cast<uint8_t>(reported_moving_ | bitj);
        } else if (reported_moving_ & bitj) {
            w.reset();
            w.str("event idle ");
            w.str(board_.jointName(j), kMaxJointName);
            if (!sendLine(w, false, kMaxBoardLine)) return false;
            reported_moving_ = static_cast<uint8_t>(reported_moving_ & ~bitj);
        }
    }
    return true;
}

}   // namespace edarm
