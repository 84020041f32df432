// Commands (docs/protocol.md section 6): the dispatch table and one handler per command.
//
// execute() looks the command up in the generated table (generated/protocol_tables.h, from
// protocol/protocol.toml), checks the argument count the schema gives, and calls the
// command's handler. A handler parses its arguments (the first bad one is reported, left to
// right), calls BoardControl, and writes the reply. Adding a command: add it to the schema,
// run `make protocol`, write its handler `Protocol::cmd<Name>` here.
#include "protocol.h"

#include "protocol_wire.h"

namespace edarm {

using wire::Num;

const Protocol::Handler Protocol::kHandlers[] = {EDARM_PROTOCOL_HANDLER_TABLE};

int8_t Protocol::commandIndex(const char *name) {
    for (uint8_t c = 0; c < static_cast<uint8_t>(Command::Count_); ++c)
        if (wire::streq(name, tables::kCommands[c].name)) return static_cast<int8_t>(c);
    return -1;
}

bool Protocol::execute(uint16_t seq, char **tok, uint8_t ntok, LineWriter &w) {
    static_assert(sizeof(kHandlers) / sizeof(kHandlers[0]) == static_cast<unsigned>(Command::Count_),
                  "one handler per command of the schema");
    last_code_ = ErrorCode::Ok;
    async_due_ = true;   // whatever it changed (motion, faults, homing) is compared next tick
    w.reset();
    int8_t c = commandIndex(tok[0]);
    if (c < 0) {
        errorLine(seq, ErrorCode::UnknownCommand, w);
        return false;
    }
    const CommandSpec &spec = tables::kCommands[c];
    Request rq;
    rq.seq = seq;
    rq.command = static_cast<Command>(c);
    rq.arg = tok + 1;
    rq.nargs = static_cast<uint8_t>(ntok - 1);
    rq.mask = 0;
    for (uint8_t j = 0; j < kMaxJoints; ++j) rq.targets[j] = 0;
    if (rq.nargs < spec.min_args || (spec.max_args != kAnyArgs && rq.nargs > spec.max_args)) {
        errorReason(seq, ErrorCode::Syntax, "args", w);
        return false;
    }
    (this->*kHandlers[c])(rq, w);
    return (spec.flags & kCommandReadOnly) != 0 && last_code_ == ErrorCode::Ok;
}

// ---- replies ------------------------------------------------------------------------------

void Protocol::errorLine(uint16_t seq, ErrorCode code, LineWriter &w) {
    last_code_ = code;
    w.reset();
    w.str("err ");
    w.seq(seq);
    w.ch(' ');
    w.str(errorCodeName(code));
}

void Protocol::errorArg(uint16_t seq, ErrorCode code, uint8_t arg, LineWriter &w) {
    errorLine(seq, code, w);
    w.str(" arg=");
    w.u32(arg);
}

void Protocol::errorReason(uint16_t seq, ErrorCode code, const char *reason, LineWriter &w) {
    errorLine(seq, code, w);
    w.str(" reason=");
    w.str(reason);
}

void Protocol::replyOk(const Request &rq, LineWriter &w) {
    w.reset();
    w.str("ok ");
    w.seq(rq.seq);
}

// The board refused (or accepted) what rq asked. A refusal names the joint it is about
// (the board's refusedJoint(), else the first joint of the frame, in board order, that
// status() shows the refusal is about) and why, where there is more than one reason.
void Protocol::replyBoard(Request &rq, ErrorCode r, LineWriter &w) {
    if (r == ErrorCode::Ok) {
        replyOk(rq, w);
        return;
    }
    errorLine(rq.seq, r, w);
    if (r == ErrorCode::QueueFull) {
        w.str(" free=0");
        return;
    }
    if (r != ErrorCode::OutOfRange && r != ErrorCode::NotHomed && r != ErrorCode::Faulted && r != ErrorCode::Busy &&
        r != ErrorCode::BadValue)
        return;
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    board_.status(status_);
    uint8_t joint = board_.refusedJoint();
    if (joint >= n || !(rq.mask & (1u << joint))) {
        joint = kNoJoint;
        for (uint8_t j = 0; j < n && joint == kNoJoint; ++j) {
            if (!(rq.mask & (1u << j))) continue;
            const JointStatus &js = status_.joint[j];
            bool hit = false;
            switch (r) {
            case ErrorCode::OutOfRange:
                hit = rq.targets[j] < info_.soft_min[j] || rq.targets[j] > info_.soft_max[j];
                break;
            case ErrorCode::NotHomed: hit = !(js.flags & kFlagHomed); break;
            case ErrorCode::Faulted: hit = js.faults != 0; break;
            case ErrorCode::Busy:
                hit = js.homing != HomingState::Homed && js.homing != HomingState::NotHomed &&
                      js.homing != HomingState::Failed;
                break;
            default: hit = js.controller == ControllerKind::Off; break;   // BadValue
            }
            if (hit) joint = j;
        }
    }
    // One-joint commands name their joint even when status cannot say why.
    if (joint == kNoJoint && rq.mask && !(rq.mask & (rq.mask - 1u)) &&
        (r == ErrorCode::Busy || r == ErrorCode::BadValue)) {
        for (uint8_t j = 0; j < n; ++j)
            if (rq.mask == (1u << j)) joint = j;
    }
    if (joint == kNoJoint) {
        if (r == ErrorCode::BadValue && rq.command == Command::Q) w.str(" reason=speed");
        return;
    }
    const JointStatus &js = status_.joint[joint];
    w.str(" joint=");
    w.str(board_.jointName(joint), kMaxJointName);
    if (r == ErrorCode::OutOfRange) {
        w.str(" min=");
        w.i32(info_.soft_min[joint]);
        w.str(" max=");
        w.i32(info_.soft_max[joint]);
    } else if (r == ErrorCode::Busy) {
        bool homing =
            js.homing != HomingState::Homed && js.homing != HomingState::NotHomed && js.homing != HomingState::Failed;
        bool absolute = rq.command == Command::Move || rq.command == Command::Step;
        w.str(homing ? " reason=homing" : absolute ? " reason=streaming" : " reason=moving");
    } else if (r == ErrorCode::BadValue) {
        // relay: the board refuses only an amplitude beyond the joint's drive limit.
        if (rq.command == Command::Relay) w.str(" arg=2");
        else if (js.controller == ControllerKind::Off) w.str(" reason=off");
        else if (rq.command == Command::Q) w.str(" reason=speed");
    }
}

// ---- argument parsing ---------------------------------------------------------------------

int8_t Protocol::jointIndex(const char *name) const {
    uint8_t n = board_.jointCount();
    for (uint8_t j = 0; j < n && j < kMaxJoints; ++j)
        if (wire::streq(name, board_.jointName(j))) return static_cast<int8_t>(j);
    return -1;
}

// Argument i (1-based) names a joint not yet named in this frame; else E_JOINT arg=i.
bool Protocol::parseJointArg(Request &rq, uint8_t i, int8_t &joint, LineWriter &w) {
    joint = jointIndex(rq.arg[i - 1]);
    if (joint < 0 || (rq.mask & (1u << joint))) {
        errorArg(rq.seq, ErrorCode::BadJoint, i, w);
        return false;
    }
    rq.mask = static_cast<uint8_t>(rq.mask | (1u << joint));
    return true;
}

// name=counts pairs from argument `first` (1-based) on, each checked whole (name, then value)
// before the next: the first bad argument is the one reported.
bool Protocol::parseJoints(Request &rq, uint8_t first, LineWriter &w) {
    for (uint8_t i = first; i <= rq.nargs; ++i) {
        char *word = rq.arg[i - 1];
        char *eq = word;
        while (*eq && *eq != '=') ++eq;
        if (!*eq) {
            errorArg(rq.seq, ErrorCode::Syntax, i, w);
            return false;
        }
        *eq = '\0';
        int8_t j = 0;
        bool named = parseJointArg(rq, i, j, w);
        *eq = '=';
        if (!named) return false;
        int32_t v = 0;
        Num r = wire::parseI32(eq + 1, v);
        if (r != Num::Ok) {
            errorArg(rq.seq, r == Num::Overflow ? ErrorCode::BadValue : ErrorCode::Syntax, i, w);
            return false;
        }
        rq.targets[j] = v;
    }
    return true;
}

// ---- handlers (one per command of the schema, in its order) -------------------------------

void Protocol::cmdHello(Request &rq, LineWriter &w) {
    // hello [nonce]: a framed hello may carry the host's session nonce (section 4).
    if (rq.nargs == 1 && !wire::isNonce(rq.arg[0])) {
        errorArg(rq.seq, ErrorCode::Syntax, 1, w);
        return;
    }
    writeHello(rq.seq, w, rq.nargs == 1 ? rq.arg[0] : 0);
}

void Protocol::cmdStatus(Request &rq, LineWriter &w) {
    replyOk(rq, w);
    w.ch(' ');
    writeStatusBody(w);
}

void Protocol::cmdHelp(Request &rq, LineWriter &w) {
    replyOk(rq, w);
    w.ch(' ');
    w.str(tables::kHelp);
}

void Protocol::cmdLimits(Request &rq, LineWriter &w) {
    replyOk(rq, w);
    uint8_t n = board_.jointCount();
    for (uint8_t j = 0; j < n && j < kMaxJoints; ++j) {
        w.ch(' ');
        w.str(board_.jointName(j), kMaxJointName);
        w.ch(':');
        w.i32(info_.soft_min[j]);
        w.ch(',');
        w.i32(info_.soft_max[j]);
    }
}

void Protocol::cmdMove(Request &rq, LineWriter &w) {
    if (!parseJoints(rq, 1, w)) return;
    replyBoard(rq, board_.moveTo(rq.mask, rq.targets), w);
}

void Protocol::cmdStep(Request &rq, LineWriter &w) {
    if (!parseJoints(rq, 1, w)) return;
    replyBoard(rq, board_.stepTo(rq.mask, rq.targets), w);
}

void Protocol::cmdCtl(Request &rq, LineWriter &w) {
    int8_t j = 0;
    if (!parseJointArg(rq, 1, j, w)) return;
    ControllerKind kind;
    const char *name = rq.arg[1];
    if (wire::streq(name, "adrc")) kind = ControllerKind::Adrc;
    else if (wire::streq(name, "pd")) kind = ControllerKind::Pd;
    else if (wire::streq(name, "off")) kind = ControllerKind::Off;
    else {
        errorArg(rq.seq, ErrorCode::Syntax, 2, w);
        return;
    }
    replyBoard(rq, board_.setController(static_cast<uint8_t>(j), kind), w);
}

namespace {
// Two numbers >= 0 in arguments 2 and 3 (pd's gains, relay's amplitude and hysteresis).
bool twoGains(char **arg, float gain[2], uint8_t &bad_arg, ErrorCode &code) {
    for (uint8_t i = 0; i < 2; ++i) {
        Num n = wire::parseFloat(arg[1 + i], gain[i]);
        if (n != Num::Ok || gain[i] < 0.0f) {
            code = n == Num::NotANumber ? ErrorCode::Syntax : ErrorCode::BadValue;
            bad_arg = static_cast<uint8_t>(2 + i);
            return false;
        }
    }
    return true;
}
}   // namespace

bool Protocol::parseJointAndTwoGains(Request &rq, int8_t &joint, float gain[2], LineWriter &w) {
    if (!parseJointArg(rq, 1, joint, w)) return false;
    uint8_t bad = 0;
    ErrorCode code = ErrorCode::Ok;
    if (!twoGains(rq.arg, gain, bad, code)) {
        errorArg(rq.seq, code, bad, w);
        return false;
    }
    return true;
}

void Protocol::cmdPd(Request &rq, LineWriter &w) {
    int8_t j = 0;
    float gain[2] = {0.0f, 0.0f};
    if (!parseJointAndTwoGains(rq, j, gain, w)) return;
    replyBoard(rq, board_.setPdGains(static_cast<uint8_t>(j), gain[0], gain[1]), w);
}

void Protocol::cmdRelay(Request &rq, LineWriter &w) {
    int8_t j = 0;
    float gain[2] = {0.0f, 0.0f};
    if (!parseJointAndTwoGains(rq, j, gain, w)) return;
    replyBoard(rq, board_.setRelay(static_cast<uint8_t>(j), gain[0], gain[1]), w);
}

void Protocol::cmdHome(Request &rq, LineWriter &w) {
    if (rq.nargs == 0) {
        uint8_t n = board_.jointCount();
        rq.mask = static_cast<uint8_t>((1u << (n < kMaxJoints ? n : kMaxJoints)) - 1u);
    }
    for (uint8_t i = 1; i <= rq.nargs; ++i) {
        int8_t j = 0;
        if (!parseJointArg(rq, i, j, w)) return;
    }
    replyBoard(rq, board_.home(rq.mask), w);
}

void Protocol::cmdStop(Request &rq, LineWriter &w) { replyBoard(rq, board_.stop(), w); }

void Protocol::cmdEstop(Request &rq, LineWriter &w) {
    board_.estop();
    replyOk(rq, w);
}

void Protocol::cmdClear(Request &rq, LineWriter &w) { replyBoard(rq, board_.clear(), w); }

void Protocol::cmdTelem(Request &rq, LineWriter &w) {
    int32_t hz = 0;
    Num n = wire::parseI32(rq.arg[0], hz);
    if (n == Num::NotANumber) {
        errorArg(rq.seq, ErrorCode::Syntax, 1, w);
        return;
    }
    if (n == Num::Overflow || hz < 0 || hz > static_cast<int32_t>(info_.telemetry_max_hz)) {
        errorArg(rq.seq, ErrorCode::BadValue, 1, w);
        w.str(" max=");
        w.u32(info_.telemetry_max_hz);
        return;
    }
    bool compact = false;
    if (rq.nargs > 1) {
        if (wire::streq(rq.arg[1], "compact")) {
            compact = true;
        } else if (!wire::streq(rq.arg[1], "text")) {
            errorArg(rq.seq, ErrorCode::BadValue, 2, w);
            return;
        }
    }
    telemetry_compact_ = compact;
    if (static_cast<uint16_t>(hz) != telemetry_hz_) {
        telemetry_hz_ = static_cast<uint16_t>(hz);
        uint32_t tps = ticksPerSecond();
        // First line on the next tick, then evenly spaced.
        telemetry_acc_ = tps > static_cast<uint32_t>(hz) ? tps - static_cast<uint32_t>(hz) : 0;
    }
    replyOk(rq, w);
    w.str(" hz=");
    w.u32(telemetry_hz_);
    if (compact) w.str(" format=compact");
}

void Protocol::cmdQ(Request &rq, LineWriter &w) {
    // An integer with an optional sign (section 2); outside 1..65535 is E_VALUE.
    int32_t ms = 0;
    Num n = wire::parseI32(rq.arg[0], ms);
    if (n == Num::Ok && (ms < 1 || ms > 65535)) n = Num::Overflow;
    if (n != Num::Ok) {
        errorArg(rq.seq, n == Num::NotANumber ? ErrorCode::Syntax : ErrorCode::BadValue, 1, w);
        return;
    }
    if (!parseJoints(rq, 2, w)) return;
    ErrorCode r = board_.queuePush(rq.mask, rq.targets, static_cast<uint16_t>(ms));
    replyBoard(rq, r, w);
    if (r == ErrorCode::Ok) {
        board_.status(status_);
        w.str(" free=");
        w.u32(status_.queue_free);
    }
}

void Protocol::cmdQclear(Request &rq, LineWriter &w) { replyBoard(rq, board_.queueClear(), w); }

}   // namespace edarm
