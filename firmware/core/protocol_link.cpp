// Link session (docs/protocol.md sections 2-4): host bytes -> lines, framing and CRC check,
// sequence numbers, the retransmission history that makes every frame apply at most once,
// session start (hello with its nonce), and writing whole lines to the TX sink.
#include "protocol.h"

#include "protocol_wire.h"

namespace edarm {

Protocol::Protocol(BoardControl &board, const BoardInfo &info, ByteSink &tx)
    : board_(board), info_(info), tx_(tx), line_len_(0), line_overflow_(false), expected_seq_(1), history_next_(0),
      telemetry_hz_(0), telemetry_compact_(false), telemetry_acc_(0), last_tick_(0), ticked_(false),
      hello_pending_(true), reported_board_faults_(0), reported_moving_(0), async_synced_(false), async_due_(true),
      seen_epoch_(0), last_code_(ErrorCode::Ok) {
    for (uint8_t i = 0; i < kSeqHistory; ++i) {
        history_[i].seq = 0;
        history_[i].len = 0;
    }
    for (uint8_t j = 0; j < kMaxJoints; ++j) {
        reported_joint_faults_[j] = 0;
        reported_homing_[j] = static_cast<uint8_t>(HomingState::NotHomed);
    }
    ProtocolCounters zero = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    counters_ = zero;
    flushHello();
}

void Protocol::flushHello() {
    if (!hello_pending_) return;
    LineWriter w;
    writeHello(0, w);
    if (sendLine(w, false, 0)) hello_pending_ = false;
}

void Protocol::announce() {
    hello_pending_ = true;
    flushHello();
}

void Protocol::hostConnected(bool connected) {
    line_len_ = 0;
    line_overflow_ = false;
    telemetry_hz_ = 0;
    telemetry_compact_ = false;
    async_due_ = true;
    if (connected) {
        // Faults still latched are reported again to the new host, after its hello.
        reported_board_faults_ = 0;
        for (uint8_t j = 0; j < kMaxJoints; ++j) reported_joint_faults_[j] = 0;
        announce();
    } else {
        hello_pending_ = false;
    }
}

bool Protocol::receive(uint8_t byte) {
    if (byte == '\n' || byte == '\r') {
        if (line_overflow_) {
            ++counters_.lines;
            ++counters_.too_long;
            LineWriter w;
            errorLine(0, ErrorCode::TooLong, w);
            w.str(" max=");
            w.u32(kMaxHostLine);
            sendLine(w, true, 0);
        } else if (line_len_ > 0) {
            line_[line_len_] = '\0';
            handleLine(line_, line_len_);
        }
        bool ended = line_overflow_ || line_len_ > 0;
        line_len_ = 0;
        line_overflow_ = false;
        return ended;
    }
    if (line_overflow_) return false;
    if (line_len_ >= kMaxHostLine) {
        line_overflow_ = true;   // discard the rest of this line, answer at its end
        return false;
    }
    line_[line_len_++] = static_cast<char>(byte);
    return false;
}

void Protocol::handleLine(char *line, uint16_t len) {
    ++counters_.lines;
    // Framed iff it ends in '*' + 8 hex digits; any other '*' means a damaged frame.
    int32_t star = -1;
    for (int32_t i = static_cast<int32_t>(len) - 1; i >= 0; --i)
        if (line[i] == '*') {
            star = i;
            break;
        }
    if (star >= 0) {
        uint16_t body_len = static_cast<uint16_t>(star);
        uint32_t want = crc32(reinterpret_cast<const uint8_t *>(line), body_len);
        bool well_formed = (len - body_len) == 9;
        uint32_t got = 0;
        for (uint16_t i = static_cast<uint16_t>(body_len + 1); well_formed && i < len; ++i) {
            int d = wire::hexDigit(line[i]);
            if (d < 0) well_formed = false;
            else got = (got << 4) | static_cast<uint32_t>(d);
        }
        if (!well_formed || got != want) {
            ++counters_.crc_errors;
            LineWriter w;
            errorLine(0, ErrorCode::Crc, w);
            if (well_formed) {
                w.str(" reason=mismatch want=");
                w.hex(want, 8);
            } else w.str(" reason=malformed");
            sendLine(w, true, 0);
            return;
        }
        line[body_len] = '\0';
        handleFrame(line, body_len, want);
        return;
    }
    handleUnframed(line, len);
}

void Protocol::handleUnframed(char *line, uint16_t len) {
    char *tok[kMaxTokens];
    bool text = wire::printable(line, len);
    uint8_t ntok = text ? wire::tokenize(line, tok, kMaxTokens) : 0;
    LineWriter w;
    int8_t c = ntok == 1 ? commandIndex(tok[0]) : -1;
    if (c >= 0 && (tables::kCommands[c].flags & kCommandUnframed)) {
        // Read-only, so a person may type it; no seq effects (not a frame).
        execute(0, tok, ntok, w);
        sendLine(w, true, 0);
        return;
    }
    if (text && ntok == 0) return;   // a line of spaces
    // Anything else needs seq and CRC (nothing without them can move a motor).
    ++counters_.crc_errors;
    errorLine(0, ErrorCode::Crc, w);
    w.str(" reason=missing");
    sendLine(w, true, 0);
}

void Protocol::handleFrame(char *body, uint16_t len, uint32_t frame_crc) {
    LineWriter w;
    char *tok[kMaxTokens];
    uint32_t seq32 = 0;
    uint8_t ntok = wire::printable(body, len) ? wire::tokenize(body, tok, kMaxTokens) : 0;
    if (ntok == 0 || wire::parseU32(tok[0], kSeqMax, seq32) != wire::Num::Ok || seq32 < kSeqMin) {
        errorLine(0, ErrorCode::Syntax, w);
        w.str(ntok == 0 ? " reason=bytes" : " reason=seq");
        sendLine(w, true, 0);
        return;
    }
    uint16_t seq = static_cast<uint16_t>(seq32);
    // A framed hello starts a session (resynchronises) unless it is a retransmission of a
    // hello still in the history: same seq and CRC, which a nonce makes unique per session.
    // Without a nonce every hello resynchronises (a new process may reuse old seqs).
    bool is_hello = (ntok == 2 || (ntok == 3 && wire::isNonce(tok[2]))) && wire::streq(tok[1], "hello");
    if (is_hello) {
        const HistoryEntry *h = ntok == 3 ? findHistory(seq) : 0;
        if (!(h && h->frame_crc == frame_crc)) {
            for (uint8_t i = 0; i < kSeqHistory; ++i) history_[i].seq = 0;
            expected_seq_ = seq;
        }
    }
    if (seq != expected_seq_) {
        const HistoryEntry *h = findHistory(seq);
        if (h && h->frame_crc == frame_crc) {
            ++counters_.duplicates;
            board_.hostActivity();
            async_due_ = true;   // a cleared host watchdog is reported (`event watchdog resume`)
            if (h->replay && ntok >= 2 && ntok <= kMaxTokens) {
                execute(seq, tok + 1, static_cast<uint8_t>(ntok - 1), w);
            } else if (h->len) {
                tx_.space() >= h->len ? (void)tx_.write(reinterpret_cast<const uint8_t *>(h->reply), h->len)
                                      : (void)++counters_.reply_drops;
                return;
            } else {
                // Reply was too long to keep: its first words say what happened.
                errorLine(seq, h->code, w);
            }
            sendLine(w, true, 0);
            return;
        }
        ++counters_.seq_errors;
        errorLine(seq, ErrorCode::Seq, w);
        w.str(" expected=");
        w.u32(expected_seq_);
        sendLine(w, true, 0);
        return;
    }
    // The expected frame: applied exactly once, whatever the command's outcome.
    ++counters_.frames_accepted;
    expected_seq_ = static_cast<uint16_t>(seq == 65535u ? 1u : seq + 1u);
    board_.hostActivity();
    async_due_ = true;   // a cleared host watchdog is reported (`event watchdog resume`)
    bool replay;
    if (ntok > kMaxTokens) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=args");
        replay = false;
    } else if (ntok < 2) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=command");
        replay = false;
    } else {
        replay = execute(seq, tok + 1, static_cast<uint8_t>(ntok - 1), w);
    }
    remember(seq, frame_crc, replay, w);
    sendLine(w, true, 0);
}

void Protocol::remember(uint16_t seq, uint32_t frame_crc, bool replay, LineWriter &w) {
    w.finish();
    HistoryEntry &h = history_[history_next_];
    history_next_ = static_cast<uint8_t>((history_next_ + 1) % kSeqHistory);
    h.seq = seq;
    h.frame_crc = frame_crc;
    h.replay = replay ? 1 : 0;
    h.code = last_code_;
    h.len = 0;
    if (!replay && w.size() <= kMaxStoredReply) {
        for (uint16_t i = 0; i < w.size(); ++i) h.reply[i] = static_cast<char>(w.data()[i]);
        h.len = static_cast<uint8_t>(w.size());
    }
}

const Protocol::HistoryEntry *Protocol::findHistory(uint16_t seq) const {
    for (uint8_t i = 0; i < kSeqHistory; ++i)
        if (history_[i].seq == seq) return &history_[i];
    return 0;
}

bool Protocol::sendLine(LineWriter &w, bool is_reply, uint16_t reserve) {
    w.finish();
    if (tx_.space() >= static_cast<size_t>(w.size()) + reserve && tx_.write(w.data(), w.size())) return true;
    if (is_reply) ++counters_.reply_drops;
    return false;
}

}   // namespace edarm
