#include "lspb.h"

#include <math.h>

namespace edarm {

namespace {
float absf(float v) { return v < 0.0f ? -v : v; }
}   // namespace

LspbProfile::LspbProfile() : count_(0), duration_(0.0f), final_(0.0f) {}

void LspbProfile::add(float duration, float p0, float v0, float a) {
    if (duration <= 0.0f || count_ >= 4) return;
    Segment &s = seg_[count_++];
    s.t0 = duration_;
    s.p0 = p0;
    s.v0 = v0;
    s.a = a;
    duration_ += duration;
}

void LspbProfile::plan(float p0, float v0, float target, float vmax, float amax) {
    count_ = 0;
    duration_ = 0.0f;
    final_ = target;
    const float d = target - p0;
    const float dir = d >= 0.0f ? 1.0f : -1.0f;
    const float along = v0 * dir;   // speed towards the target
    const float brake_distance = (v0 * v0) / (2.0f * amax);
    if (along < 0.0f || brake_distance > absf(d)) {
        // Moving away, or too fast to stop in time: come to rest first, then go.
        const float t_stop = absf(v0) / amax;
        const float a = v0 > 0.0f ? -amax : amax;
        const float p_stop = p0 + v0 * t_stop + 0.5f * a * t_stop * t_stop;
        add(t_stop, p0, v0, a);
        planRestless(p_stop, 0.0f, target, vmax, amax);
    } else {
        planRestless(p0, v0, target, vmax, amax);
    }
}

// Precondition: v0 points at the target (or is 0) and the target is at least the braking
// distance away, so accelerate-cruise-decelerate reaches it.
void LspbProfile::planRestless(float p0, float v0, float target, float vmax, float amax) {
    const float d = target - p0;
    const float dist = absf(d);
    if (dist <= 0.0f && v0 == 0.0f) return;
    const float dir = d >= 0.0f ? 1.0f : -1.0f;
    const float u0 = absf(v0);
    float vp = sqrtf(amax * dist + 0.5f * u0 * u0);   // triangular peak
    if (vp > vmax) vp = vmax;
    if (vp < u0 && u0 <= vmax) vp = u0;   // rounding guard
    const float t1 = absf(vp - u0) / amax;
    const float a1 = vp >= u0 ? amax : -amax;
    const float d1 = 0.5f * (u0 + vp) * t1;
    const float t3 = vp / amax;
    const float d3 = 0.5f * vp * t3;
    float d2 = dist - d1 - d3;
    if (d2 < 0.0f) d2 = 0.0f;   // float rounding of the triangular case
    const float t2 = vp > 0.0f ? d2 / vp : 0.0f;
    add(t1, p0, dir * u0, dir * a1);
    add(t2, p0 + dir * d1, dir * vp, 0.0f);
    add(t3, p0 + dir * (d1 + d2), dir * vp, -dir * amax);
}

void LspbProfile::planStop(float p0, float v0, float amax) {
    count_ = 0;
    duration_ = 0.0f;
    const float t_stop = absf(v0) / amax;
    const float a = v0 > 0.0f ? -amax : amax;
    final_ = p0 + v0 * t_stop + 0.5f * a * t_stop * t_stop;
    add(t_stop, p0, v0, a);
}

void LspbProfile::sample(float t, float &position, float &velocity) const {
    float acceleration;
    sample(t, position, velocity, acceleration);
}

void LspbProfile::sample(float t, float &position, float &velocity, float &acceleration) const {
    if (t >= duration_ || count_ == 0) {
        position = final_;
        velocity = 0.0f;
        acceleration = 0.0f;
        return;
    }
    uint8_t i = 0;
    while (i + 1 < count_ && t >= seg_[i + 1].t0) ++i;
    const Segment &s = seg_[i];
    const float tau = t - s.t0;
    position = s.p0 + s.v0 * tau + 0.5f * s.a * tau * tau;
    velocity = s.v0 + s.a * tau;
    acceleration = s.a;
}

}   // namespace edarm
