// Fixed-size single-producer / single-consumer byte ring, lock-free. On the Due the
// producer and consumer are loop() and the SysTick tick (one core, in-order), on the
// SIL both are the emulator thread. Capacity is N-1 bytes (one slot tells full from empty).
#ifndef EDARM_RING_BUFFER_H
#define EDARM_RING_BUFFER_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <atomic>

namespace edarm {

template <uint16_t N> class SpscRing {
    static_assert(N >= 2 && (N & (N - 1)) == 0, "ring size must be a power of two");

public:
    SpscRing() : head_(0), tail_(0) {}

    // Producer side.
    size_t space() const {
        uint16_t h = head_.load(std::memory_order_relaxed);
        uint16_t t = tail_.load(std::memory_order_acquire);
        return (N - 1) - static_cast<uint16_t>((h - t) & (N - 1));
    }
    bool push(uint8_t b) {
        uint16_t h = head_.load(std::memory_order_relaxed);
        uint16_t next = static_cast<uint16_t>((h + 1) & (N - 1));
        if (next == tail_.load(std::memory_order_acquire)) return false;
        buf_[h] = b;
        head_.store(next, std::memory_order_release);
        return true;
    }
    // All or nothing: returns false (writes nothing) when the bytes do not fit. Bulk: at
    // most two copies and one release store of head_ (a line, not a barrier per byte).
    bool pushAll(const uint8_t *data, size_t len) {
        if (len > space()) return false;
        pushSome(data, len);
        return true;
    }
    // As many as fit; returns the count written.
    size_t pushSome(const uint8_t *data, size_t len) {
        const uint16_t h = head_.load(std::memory_order_relaxed);
        const uint16_t t = tail_.load(std::memory_order_acquire);
        const size_t room = (N - 1) - static_cast<uint16_t>((h - t) & (N - 1));
        const size_t n = len < room ? len : room;
        const size_t first = n < static_cast<size_t>(N - h) ? n : static_cast<size_t>(N - h);
        if (first) memcpy(buf_ + h, data, first);
        if (n > first) memcpy(buf_, data + first, n - first);
        head_.store(static_cast<uint16_t>((h + n) & (N - 1)), std::memory_order_release);
        return n;
    }

    // Consumer side.
    size_t available() const {
        uint16_t h = head_.load(std::memory_order_acquire);
        uint16_t t = tail_.load(std::memory_order_relaxed);
        return static_cast<uint16_t>((h - t) & (N - 1));
    }
    bool pop(uint8_t &b) {
        uint16_t t = tail_.load(std::memory_order_relaxed);
        if (t == head_.load(std::memory_order_acquire)) return false;
        b = buf_[t];
        tail_.store(static_cast<uint16_t>((t + 1) & (N - 1)), std::memory_order_release);
        return true;
    }
    size_t popSome(uint8_t *out, size_t cap) {
        const uint16_t t = tail_.load(std::memory_order_relaxed);
        const uint16_t h = head_.load(std::memory_order_acquire);
        const size_t avail = static_cast<uint16_t>((h - t) & (N - 1));
        const size_t n = cap < avail ? cap : avail;
        const size_t first = n < static_cast<size_t>(N - t) ? n : static_cast<size_t>(N - t);
        if (first) memcpy(out, buf_ + t, first);
        if (n > first) memcpy(out + first, buf_, n - first);
        tail_.store(static_cast<uint16_t>((t + n) & (N - 1)), std::memory_order_release);
        return n;
    }
    // Consumer drops everything pending (e.g. the Due while no host has the port open).
    void discard() { tail_.store(head_.load(std::memory_order_acquire), std::memory_order_release); }

    static size_t capacity() { return N - 1; }

private:
    uint8_t buf_[N];
    std::atomic<uint16_t> head_;   // written by the producer only
    std::atomic<uint16_t> tail_;   // written by the consumer only
};

}   // namespace edarm
#endif
