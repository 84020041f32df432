// Timed setpoint queue for streamed trajectories: each entry moves the joints in its mask
// linearly from their previous queued target to the new one in duration_ticks control
// ticks. Bounded (depth from the generated header); the board checks every entry before
// it is pushed (homed, soft limits, speed), so the player only interpolates. push() (main
// loop) works out each joint's step per tick once; step() (the control interrupt) is integer:
// reference = start + step * elapsed, the target exactly on the last tick.
#ifndef EDARM_SETPOINT_QUEUE_H
#define EDARM_SETPOINT_QUEUE_H

#include <stdint.h>

#include "board_control.h"
#include "fixed_point.h"

namespace edarm {

struct TimedSetpoint {
    uint8_t mask;
    uint16_t duration_ticks;   // >= 1
    int32_t target[kMaxJoints];
    int32_t step_q24[kMaxJoints];   // set by SetpointPlayer::push: counts per tick, Q24
};

template <uint16_t Depth> class SetpointRing {
public:
    SetpointRing() : head_(0), count_(0) {}
    bool push(const TimedSetpoint &s) {
        if (count_ == Depth) return false;
        items_[(head_ + count_) % Depth] = s;
        ++count_;
        return true;
    }
    bool pop(TimedSetpoint &out) {
        if (count_ == 0) return false;
        out = items_[head_];
        head_ = static_cast<uint16_t>((head_ + 1) % Depth);
        --count_;
        return true;
    }
    void clear() {
        head_ = 0;
        count_ = 0;
    }
    uint16_t size() const { return count_; }
    uint16_t freeSlots() const { return static_cast<uint16_t>(Depth - count_); }
    static uint16_t depth() { return Depth; }

private:
    TimedSetpoint items_[Depth];
    uint16_t head_;
    uint16_t count_;
};

// Plays the queue: one segment at a time, the next one starting the tick after the
// previous one reached its target (no sample is repeated). When the queue runs dry the
// joints stay at their last target.
template <uint16_t Depth> class SetpointPlayer {
public:
    SetpointPlayer() : active_(false), elapsed_(0), streaming_mask_(0), applied_(0) {
        for (uint8_t j = 0; j < kMaxJoints; ++j) {
            start_q8_[j] = 0;
            tail_[j] = 0.0f;
            tail_speed_[j] = 0.0f;
        }
        tail_seconds_ = 0.0f;
        current_.mask = 0;
        current_.duration_ticks = 1;
    }

    // The last target queued for joint j (where the next entry starts from).
    float tailTarget(uint8_t j) const { return tail_[j]; }
    // Speed (counts/s) of the last queued segment of joint j, 0 when it is not streaming
    // (the queue ran dry: it stopped), and that segment's duration (s, 0 likewise).
    float tailSpeed(uint8_t j) const { return (streaming_mask_ & (1u << j)) ? tail_speed_[j] : 0.0f; }
    float tailSeconds(uint8_t j) const { return (streaming_mask_ & (1u << j)) ? tail_seconds_ : 0.0f; }
    // Joints with a queued or running entry.
    uint8_t streamingMask() const { return streaming_mask_; }
    bool idle() const { return !active_ && queue_.size() == 0; }

    // `from` holds every joint's current reference; used for joints new to the stream.
    // `seconds`: the entry's duration, for the speed the board's acceleration check compares
    // the next entry with (0 = unknown: counted as a stop).
    // A joint's segment starts where its previous one ended (or, new to the stream, at its
    // reference now: the board refuses motion commands for a streaming joint, and a holding one
    // keeps its reference, so that is where it still is when the segment starts).
    bool push(const TimedSetpoint &setpoint, const float from[kMaxJoints], float seconds = 0.0f) {
        if (queue_.freeSlots() == 0) return false;
        Prepared p;
        prepare(setpoint, from, seconds, streaming_mask_, p);
        return commit(p);
    }

    // push() in two halves, so that its float work runs with the control interrupt enabled:
    // prepare() (main loop, unmasked) works out the entry's steps and speeds for the joints
    // streaming in `streaming` (streamingMask() as the caller snapshotted it; only the main
    // loop writes the tails it reads); commit() (masked) queues it, valid only while
    // streamingMask() still equals `streaming` on the entry's joints. Same result as push().
    struct Prepared {
        TimedSetpoint s;
        float speed[kMaxJoints];   // counts/s of the new segment (0 when seconds is 0)
        float seconds;
    };
    void prepare(const TimedSetpoint &setpoint, const float from[kMaxJoints], float seconds, uint8_t streaming,
                 Prepared &out) const {
        out.s = setpoint;
        out.seconds = seconds;
        for (uint8_t j = 0; j < kMaxJoints; ++j) {
            const uint8_t bit = static_cast<uint8_t>(1u << j);
            out.s.step_q24[j] = 0;
            out.speed[j] = 0.0f;
            if (!(out.s.mask & bit)) continue;
            const float start = (streaming & bit) ? tail_[j] : from[j];
            const float per_tick =
                (static_cast<float>(out.s.target[j]) - start) / static_cast<float>(out.s.duration_ticks);
            out.s.step_q24[j] = fx::fromFloat(per_tick, 24);
            out.speed[j] = seconds > 0.0f ? (static_cast<float>(out.s.target[j]) - start) / seconds : 0.0f;
        }
    }
    bool commit(const Prepared &p) {
        if (!queue_.push(p.s)) return false;
        for (uint8_t j = 0; j < kMaxJoints; ++j)
            if (p.s.mask & (1u << j)) {
                tail_speed_[j] = p.speed[j];
                tail_[j] = static_cast<float>(p.s.target[j]);
            }
        tail_seconds_ = p.seconds;
        streaming_mask_ = static_cast<uint8_t>(streaming_mask_ | p.s.mask);
        return true;
    }
    // The last segment's speed and duration as pushed, whether or not the joint still streams.
    float lastSpeed(uint8_t j) const { return tail_speed_[j]; }
    float lastSeconds() const { return tail_seconds_; }

    // Advance one tick (integer). refs (Q8 counts), vels (Q8 counts/s): joints in the running
    // entry's mask are overwritten. rate = ticks per second. Returns the mask of joints the
    // queue drives this tick (0 when idle).
    uint8_t step(int32_t refs_q8[kMaxJoints], int32_t vels_q8[kMaxJoints], int32_t rate) {
        if (!active_) {
            if (!queue_.pop(current_)) {
                streaming_mask_ = 0;
                return 0;
            }
            for (uint8_t j = 0; j < kMaxJoints; ++j) start_q8_[j] = refs_q8[j];
            elapsed_ = 0;
            active_ = true;
            ++applied_;
        }
        ++elapsed_;
        const bool last = elapsed_ >= current_.duration_ticks;
        for (uint8_t j = 0; j < kMaxJoints; ++j) {
            if (!(current_.mask & (1u << j))) continue;
            const int32_t step = current_.step_q24[j];
            refs_q8[j] =
                last ? fx::shl32(current_.target[j], 8) : start_q8_[j] + fx::narrow(fx::mul(step, elapsed_), 16);
            vels_q8[j] = fx::narrow(fx::mul(step, rate), 16);
        }
        const uint8_t driven = current_.mask;
        if (last) {
            active_ = false;
            if (queue_.size() == 0) {
                streaming_mask_ = 0;
                for (uint8_t j = 0; j < kMaxJoints; ++j)
                    if (driven & (1u << j)) vels_q8[j] = 0;
            }
        }
        return driven;
    }

    void clear() {
        queue_.clear();
        active_ = false;
        streaming_mask_ = 0;
    }
    uint16_t freeSlots() const { return queue_.freeSlots(); }
    uint16_t depth() const { return Depth; }
    uint32_t applied() const { return applied_; }

private:
    SetpointRing<Depth> queue_;
    TimedSetpoint current_;
    bool active_;
    uint16_t elapsed_;
    uint8_t streaming_mask_;
    uint32_t applied_;
    int32_t start_q8_[kMaxJoints];
    float tail_[kMaxJoints];
    float tail_speed_[kMaxJoints];
    float tail_seconds_;
};

}   // namespace edarm
#endif
