// Test rig: a Board closed around a simple per-joint plant (double integrator with the
// model's b0, viscous friction, a limit switch below a chosen position and a hard stop),
// on a virtual clock. Test-only: float/double freely, no claims about the real arm.
#ifndef EDARM_BOARD_RIG_H
#define EDARM_BOARD_RIG_H

#include <math.h>
#include <string.h>

#include "board.h"

namespace rig {

using namespace edarm;

struct PlantJoint {
    double pos;            // counts (plant coordinates)
    double vel;            // counts/s
    double b0;             // counts/s^2 per unit drive
    double friction;       // 1/s
    double switch_below;   // limit switch closed while pos <= this
    double hard_stop;      // pos cannot go below this
    double load;           // constant disturbance acceleration (counts/s^2), e.g. gravity
    bool jam;              // true: the joint cannot move (stall test)
};

struct Rig {
    Board board;
    PlantJoint plant[kMaxJoints];
    BoardInputs in;
    BoardOutputs out;
    bool plant_drives_switches;   // false: the test sets in.limit_switch itself
    bool host_polls;              // true: a valid frame every tick (feeds the host watchdog)
    char tx[65536];
    size_t tx_len;

    explicit Rig(uint32_t boot_id = 1)
        : board(boot_id, ResetCause::PowerOn), plant_drives_switches(true), host_polls(true), tx_len(0) {
        memset(&in, 0, sizeof in);
        in.host_connected = true;
        for (int j = 0; j < kMaxJoints; ++j) {
            PlantJoint &p = plant[j];
            p.pos = 0.0;
            p.vel = 0.0;
            p.b0 = j < gains::kJointCount ? gains::kJoints[j].adrc.b0 : 50000.0;
            p.friction = 5.0;
            p.switch_below = -100.0;
            p.hard_stop = -400.0;
            p.load = 0.0;
            p.jam = false;
        }
    }

    void sense() {
        for (int j = 0; j < kMaxJoints; ++j) {
            in.encoder_count[j] = static_cast<int32_t>(floor(plant[j].pos));
            if (plant_drives_switches) in.limit_switch[j] = plant[j].pos <= plant[j].switch_below;
        }
    }

    void integrate() {
        const double dt = gains::kSamplePeriodS;
        for (int j = 0; j < gains::kJointCount; ++j) {
            PlantJoint &p = plant[j];
            if (p.jam) {
                p.vel = 0.0;
                continue;
            }
            const BridgeCommand &c = out.bridge[j];
            double acc = p.load - p.friction * p.vel;
            if (c.mode() == BridgeMode::Drive) acc += p.b0 * c.duty() * gains::kJoints[j].drive_polarity;
            p.vel += acc * dt;
            if (c.mode() == BridgeMode::Brake) p.vel *= exp(-200.0 * dt);
            p.pos += p.vel * dt;
            if (p.pos < p.hard_stop) {
                p.pos = p.hard_stop;
                p.vel = 0.0;
            }
        }
    }

    void drain() {
        uint8_t buf[512];
        size_t n;
        while ((n = board.txRing().popSome(buf, sizeof buf)) > 0) {
            if (tx_len + n >= sizeof tx - 1) tx_len = 0;   // keep the tail only
            memcpy(tx + tx_len, buf, n);
            tx_len += n;
            tx[tx_len] = 0;
        }
    }

    // One control period: sensors -> board tick -> plant.
    void step(int n = 1) {
        for (int i = 0; i < n; ++i) {
            sense();
            if (host_polls) board.hostActivity();
            board.tick(in, out);
            integrate();
            drain();
        }
    }

    // Tick until pred() holds or max ticks pass; returns ticks taken (-1 = never).
    template <class Pred> int stepUntil(Pred pred, int max_ticks) {
        for (int i = 1; i <= max_ticks; ++i) {
            step();
            if (pred()) return i;
        }
        return -1;
    }

    JointStatus joint(int j) const {
        BoardStatus st;
        board.status(st);
        return st.joint[j];
    }
    BoardStatus status() const {
        BoardStatus st;
        board.status(st);
        return st;
    }

    // Home joints in mask on the plant's switches; returns true when all are homed.
    bool homeAll(uint8_t mask) {
        if (board.home(mask) != ErrorCode::Ok) return false;
        for (int i = 0; i < 60000; ++i) {
            step();
            BoardStatus st = status();
            bool done = true;
            for (int j = 0; j < gains::kJointCount; ++j)
                if ((mask >> j) & 1u) done = done && st.joint[j].homing == HomingState::Homed;
            if (done) return true;
        }
        return false;
    }

    void clearTx() {
        tx_len = 0;
        tx[0] = 0;
    }
};

inline uint8_t maskOf(int j) { return static_cast<uint8_t>(1u << j); }

}   // namespace rig
#endif
