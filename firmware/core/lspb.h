// Trapezoidal (LSPB: linear segment, parabolic blends) point-to-point profile within a
// speed and acceleration limit, starting from the current reference and velocity, so a
// new move or a stop can be issued while a joint is moving. Built from at most four
// constant-acceleration segments: [stop first if the target is behind or too close to
// brake for], accelerate, cruise, decelerate. Sampled at t = ticks * T, so there is no
// accumulated rounding; the last sample is the target exactly.
#ifndef EDARM_LSPB_H
#define EDARM_LSPB_H

#include <stdint.h>

namespace edarm {

class LspbProfile {
public:
    LspbProfile();

    // Plan from (p0, v0) to rest at target. vmax, amax > 0. v0 may exceed vmax (slowed down).
    void plan(float p0, float v0, float target, float vmax, float amax);
    // Decelerate from (p0, v0) to rest as fast as amax allows.
    void planStop(float p0, float v0, float amax);

    // Reference position, velocity (and acceleration) t seconds after planning.
    void sample(float t, float &position, float &velocity) const;
    void sample(float t, float &position, float &velocity, float &acceleration) const;
    float duration() const { return duration_; }
    float finalPosition() const { return final_; }
    bool finished(float t) const { return t >= duration_; }
    uint8_t segmentCount() const { return count_; }
    float segmentStart(uint8_t i) const { return seg_[i].t0; }   // s after planning

private:
    struct Segment {
        float t0;   // start time
        float p0;   // start position
        float v0;   // start velocity
        float a;    // constant acceleration
    };
    void add(float duration, float p0, float v0, float a);
    void planRestless(float p0, float v0, float target, float vmax, float amax);

    Segment seg_[4];
    uint8_t count_;
    float duration_;
    float final_;
};

}   // namespace edarm
#endif
