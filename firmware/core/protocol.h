// The host link: line-oriented ASCII frames with CRC-32 and sequence numbers
// (docs/protocol.md is the specification; tests/golden/protocol_vectors.txt the examples).
//
// Files, one job each:
//   protocol_wire.{h,cpp}   wire format: number / token grammar, CRC-32 table, LineWriter
//   protocol_link.cpp       link session: lines, framing, seq, retransmission history, hello
//   protocol_commands.cpp   commands: the dispatch table, one handler per command
//   protocol_reports.cpp    reports: hello and status bodies, telemetry, fault / event lines
//   generated/protocol_tables.h   enums, names, command table (from protocol/protocol.toml)
//
// The protocol runs inside the control tick. It parses and validates host lines, calls
// BoardControl (never touching joints itself), and writes whole reply / telemetry / fault /
// event lines into a bounded TX ring owned by the board. It never blocks and never allocates.
//
// Wiring (per control tick, in this order):
//     protocol.service(rx_ring, kBytesPerTick);   // parse what arrived, reply
//     board.tick(...);                             // control
//     protocol.tick(now_tick);                     // telemetry, fault / event lines
//   and whenever the host opens or closes the port: protocol.hostConnected(true/false).
//   Output goes to a ByteSink; RingSink<SpscRing<N>> adapts the board's TX ring
//   (ring_buffer.h). The protocol never discards TX itself (that is the consumer's side:
//   the glue drops TX while no host listens).
//
// TX policy (docs/protocol.md, "Output and flow control"):
//   * every line is written whole or not at all;
//   * service() stops reading RX while the TX ring has less than kMaxBoardLine bytes free,
//     so a reply always fits (back-pressure to the host instead of a lost reply);
//   * telemetry is only written if kMaxBoardLine bytes stay free after it, else it is skipped
//     and counted (telemetry_skipped); fault / event lines wait for room (they are derived from
//     board state and retried every tick, never lost);
//   * a reply that still does not fit (only possible through receive(), which cannot push back)
//     is counted (reply_drops); the frame is in the retransmission history, so the host's
//     retransmission gets the same reply again without applying the frame twice.
//   Size the TX ring at >= 2 * kMaxBoardLine (2048 recommended).
#ifndef EDARM_PROTOCOL_H
#define EDARM_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#include "board_control.h"

namespace edarm {

namespace wire {
class LineWriter;   // protocol_wire.h
}

// kProtocolVersion, kMaxHostLine (159: 160 bytes with the \n), kMaxBoardLine (800, terminator
// and CRC included; the worst-case status line is 783 bytes, bound checked in
// protocol_reports.cpp), kMaxJointName (16; longer names are cut in output), kSeqHistory (16)
// come from the schema (generated/protocol_tables.h via board_control.h).
// Longest reply remembered for a retransmission (replies to commands that change state
// are short; the longest, an E_RANGE naming a 16-character joint with two 11-character
// limits, is 82 bytes: "err 65535 E_RANGE joint=... min=-2147483648 max=-2147483648*CRC32HEX\n";
// an E_BUSY / E_VALUE with joint= and reason= is shorter).
static const uint8_t kMaxStoredReply = 84;
// Tokens in one host frame: seq, command, q's duration, one per joint, plus one spare.
static const uint8_t kMaxTokens = kMaxJoints + 4;

// Where board lines go. write() is all or nothing: a line is never written in part.
class ByteSink {
public:
    virtual size_t space() const = 0;
    virtual bool write(const uint8_t *data, size_t len) = 0;

protected:
    ~ByteSink() {}
};

// Adapts any ring with space() and pushAll(data, len) (e.g. SpscRing<N>) to a ByteSink.
template <class Ring> class RingSink : public ByteSink {
public:
    explicit RingSink(Ring &ring) : ring_(ring) {}
    size_t space() const { return ring_.space(); }
    bool write(const uint8_t *data, size_t len) { return ring_.pushAll(data, len); }

private:
    Ring &ring_;
};

// What hello reports and what the protocol needs to know about the build. The board fills
// it from the generated gains header (config hash, period, telemetry limit) and its own
// version / boot id. Soft limits are only used to name the limit in an E_RANGE reply;
// the board alone decides what is in range.
struct BoardInfo {
    const char *firmware_version;   // e.g. "0.1.0" (no spaces)
    const char *config_hash;        // CONFIG_HASH of the generated header (no spaces)
    uint32_t boot_id;               // differs at every boot (printed as 8 hex digits)
    ResetCause reset_cause;
    uint32_t sample_period_us;      // control period (1000 = 1 kHz)
    uint16_t telemetry_max_hz;      // kTelemetryMaxHz of the generated header
    uint16_t queue_capacity;        // timed setpoint queue depth (reported in hello)
    int32_t soft_min[kMaxJoints];   // counts
    int32_t soft_max[kMaxJoints];
};

// Link statistics (reported in status / telemetry, see docs/protocol.md).
struct ProtocolCounters {
    uint32_t lines;             // host lines received (empty lines not counted)
    uint32_t frames_accepted;   // intact frames with the expected seq (applied once)
    uint32_t crc_errors;        // E_CRC
    uint32_t seq_errors;        // E_SEQ
    uint32_t duplicates;        // retransmissions answered from the history
    uint32_t too_long;          // E_TOO_LONG
    uint32_t reply_drops;       // replies that did not fit the TX ring (see TX policy)
    uint32_t telemetry_sent;
    uint32_t telemetry_skipped;   // telemetry lines skipped because TX was full
};

class Protocol {
public:
    // `tx` leads to the board-owned TX ring the glue drains into the serial port. The
    // constructor queues the boot `hello` (the glue discards TX while no host listens).
    // `info` must outlive the protocol (it is not copied).
    Protocol(BoardControl &board, const BoardInfo &info, ByteSink &tx);

    // Feed one received byte; a completed line is handled at once (may write a reply).
    // Returns true when the byte ended a line.
    bool receive(uint8_t byte);
    // True while TX has room for the longest reply (service() reads RX only then).
    bool readyForInput() const { return tx_.space() >= kMaxBoardLine; }
    // Consume up to max_bytes from rx (any ring with pop(uint8_t&)) and at most max_lines
    // complete lines, while the TX side can take a full reply; returns the number of bytes
    // consumed. What is left stays for the next tick. A status line costs ~13 k Cortex-M3
    // instructions (tests/protocol/bench_protocol_m3.py): max_lines bounds the tick's cost.
    template <class Ring> uint16_t service(Ring &rx, uint16_t max_bytes, uint8_t max_lines = 0xFF) {
        uint16_t n = 0;
        uint8_t lines = 0;
        uint8_t b;
        while (n < max_bytes && lines < max_lines && readyForInput() && rx.pop(b)) {
            if (receive(b)) ++lines;
            ++n;
        }
        return n;
    }
    // Once per control tick, after the board's tick: telemetry at the requested rate,
    // `fault` lines for newly latched faults, `event` lines for state changes (looked for
    // only after a command, or when the board's reportEpoch() moved: not a diff per tick).
    // now_tick = control ticks since boot (BoardStatus::tick).
    void tick(uint32_t now_tick);
    // Host opened (true) or closed (false) the port. Open: stale TX is flushed and a `hello`
    // queued. Close: TX flushed, telemetry off (a new host must ask for it again).
    void hostConnected(bool connected);
    // Queue a spontaneous `hello -` line (e.g. on request of the glue).
    void announce();

    uint16_t expectedSeq() const { return expected_seq_; }
    uint16_t telemetryHz() const { return telemetry_hz_; }
    const ProtocolCounters &counters() const { return counters_; }

private:
    typedef wire::LineWriter LineWriter;
    struct HistoryEntry {
        uint32_t frame_crc;   // CRC of the frame, to tell a retransmission from a reused seq
        uint16_t seq;         // 0 = empty slot
        uint8_t replay;       // 1 = read-only command: run it again instead of replaying text
        uint8_t len;          // 0 = reply was too long to keep: rebuilt from `code`
        ErrorCode code;
        char reply[kMaxStoredReply];
    };
    // One command being executed: its words and what the board was asked (for the reply).
    struct Request {
        uint16_t seq;   // 0 = unframed ("-" in the reply)
        Command command;
        char **arg;   // the words after the command
        uint8_t nargs;
        uint8_t mask;   // joints the command names (for refusal details)
        int32_t targets[kMaxJoints];
    };
    typedef void (Protocol::*Handler)(Request &rq, LineWriter &w);

    // protocol_link.cpp: lines, frames, seq and history.
    void handleLine(char *line, uint16_t len);
    void handleFrame(char *body, uint16_t len, uint32_t frame_crc);
    void handleUnframed(char *line, uint16_t len);
    bool sendLine(LineWriter &w, bool is_reply, uint16_t reserve);
    void remember(uint16_t seq, uint32_t frame_crc, bool replay, LineWriter &w);
    const HistoryEntry *findHistory(uint16_t seq) const;
    void flushHello();

    // protocol_commands.cpp: dispatch and one handler per command (generated declarations).
    // Executes the command in tok[0] with its arguments; writes the reply into w. Returns
    // true if the command only reads (a retransmission runs it again).
    bool execute(uint16_t seq, char **tok, uint8_t ntok, LineWriter &w);
    static const Handler kHandlers[];
    static int8_t commandIndex(const char *name);   // -1 if unknown
    EDARM_PROTOCOL_HANDLER_DECLS
    bool parseJoints(Request &rq, uint8_t first, LineWriter &w);
    bool parseJointArg(Request &rq, uint8_t i, int8_t &joint, LineWriter &w);
    // `CMD JOINT A B` (pd, relay): false after replying with the error
    bool parseJointAndTwoGains(Request &rq, int8_t &joint, float gain[2], LineWriter &w);
    void replyOk(const Request &rq, LineWriter &w);
    void replyBoard(Request &rq, ErrorCode r, LineWriter &w);
    void errorLine(uint16_t seq, ErrorCode code, LineWriter &w);
    void errorArg(uint16_t seq, ErrorCode code, uint8_t arg, LineWriter &w);
    void errorReason(uint16_t seq, ErrorCode code, const char *reason, LineWriter &w);
    int8_t jointIndex(const char *name) const;

    // protocol_reports.cpp: what the board reports.
    void writeHello(uint16_t seq, LineWriter &w, const char *nonce = 0);
    void writeStatusBody(LineWriter &w);
    bool emitAsync();   // false: a line did not fit, try again next tick
    void writeCompactTelemetry(LineWriter &w);
    uint32_t ticksPerSecond() const;

    BoardControl &board_;
    const BoardInfo &info_;
    ByteSink &tx_;
    char line_[kMaxHostLine + 1];
    uint16_t line_len_;
    bool line_overflow_;
    uint16_t expected_seq_;
    HistoryEntry history_[kSeqHistory];
    uint8_t history_next_;
    uint16_t telemetry_hz_;
    bool telemetry_compact_;   // `telem <hz> compact`: T lines instead of t lines
    uint32_t telemetry_acc_;
    uint32_t last_tick_;
    bool ticked_;
    bool hello_pending_;
    // Last state reported through fault / event lines (diffed against BoardStatus).
    uint16_t reported_board_faults_;
    uint16_t reported_joint_faults_[kMaxJoints];
    uint8_t reported_homing_[kMaxJoints];
    uint8_t reported_moving_;
    bool async_synced_;     // first tick seen: homing / moving state snapshotted
    bool async_due_;        // compare status with what was reported at the next tick
    uint32_t seen_epoch_;   // board_.reportEpoch() at the last comparison
    ErrorCode last_code_;   // code of the reply being built (for the history)
    BoardStatus status_;    // scratch, filled by board_.status()
    ProtocolCounters counters_;
};

// Wire names (docs/protocol.md). Return "?" for an out-of-range value.
const char *errorCodeName(ErrorCode code);
const char *controllerName(ControllerKind kind);
const char *homingStateName(HomingState state);
const char *resetCauseName(ResetCause cause);

}   // namespace edarm
#endif
