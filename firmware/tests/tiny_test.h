// Minimal test harness for the firmware unit tests: no exceptions, no heap, one binary
// per test file. CHECK records a failure and continues; the process exit code is the
// number of failed checks (0 = pass), so `make tests` and pytest see failures.
#ifndef EDARM_TINY_TEST_H
#define EDARM_TINY_TEST_H

#include <math.h>
#include <stdio.h>

namespace tiny {
struct Registry {
    typedef void (*Fn)();
    static const int kMax = 128;
    const char *names[kMax];
    Fn fns[kMax];
    int count;
    int failures;
    const char *current;
    static Registry &get() {
        static Registry r;
        return r;
    }
};
struct Add {
    Add(const char *name, Registry::Fn fn) {
        Registry &r = Registry::get();
        if (r.count < Registry::kMax) {
            r.names[r.count] = name;
            r.fns[r.count] = fn;
            ++r.count;
        }
    }
};
inline void fail(const char *file, int line, const char *what) {
    Registry &r = Registry::get();
    ++r.failures;
    printf("FAIL %s:%d [%s] %s\n", file, line, r.current, what);
}
inline int run_all(const char *suite) {
    Registry &r = Registry::get();
    for (int i = 0; i < r.count; ++i) {
        const int before = r.failures;
        r.current = r.names[i];
        r.fns[i]();
        printf("%s %s.%s\n", r.failures == before ? "ok  " : "FAIL", suite, r.names[i]);
    }
    printf("%s: %d tests, %d failed checks\n", suite, r.count, r.failures);
    return r.failures > 255 ? 255 : r.failures;
}
}   // namespace tiny

#define TEST(name)                                                                                                     \
    static void test_##name();                                                                                         \
    static tiny::Add add_##name(#name, &test_##name);                                                                  \
    static void test_##name()

#define CHECK(cond)                                                                                                    \
    do {                                                                                                               \
        if (!(cond)) tiny::fail(__FILE__, __LINE__, #cond);                                                            \
    } while (0)

#define CHECK_EQ(a, b)                                                                                                 \
    do {                                                                                                               \
        const double va_ = (double)(a), vb_ = (double)(b);                                                             \
        if (!(va_ == vb_)) {                                                                                           \
            char msg_[256];                                                                                            \
            snprintf(msg_, sizeof msg_, "%s == %s (%.9g vs %.9g)", #a, #b, va_, vb_);                                  \
            tiny::fail(__FILE__, __LINE__, msg_);                                                                      \
        }                                                                                                              \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                                                          \
    do {                                                                                                               \
        const double va_ = (double)(a), vb_ = (double)(b);                                                             \
        if (!(fabs(va_ - vb_) <= (double)(tol))) {                                                                     \
            char msg_[256];                                                                                            \
            snprintf(msg_, sizeof msg_, "%s ~ %s (%.9g vs %.9g, tol %g)", #a, #b, va_, vb_, (double)(tol));            \
            tiny::fail(__FILE__, __LINE__, msg_);                                                                      \
        }                                                                                                              \
    } while (0)

#define TEST_MAIN(suite)                                                                                               \
    int main() { return tiny::run_all(suite); }

#endif
