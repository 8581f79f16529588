/* A minimal test harness: CHECK macros count checks and failures, RUN runs a
 * test function, test_result() is main's return value. A test function that
 * checked nothing, or an executable that ran no check, fails. */
#ifndef LN_TEST_UTIL_H
#define LN_TEST_UTIL_H

#include <stdio.h>

extern int test_failures;
extern int test_checks;

void test_fail(const char *file, int line, const char *what, long long a, long long b);

#define CHECK(cond)                                                                        \
    do {                                                                                   \
        test_checks++;                                                                     \
        if (!(cond)) {                                                                     \
            test_fail(__FILE__, __LINE__, #cond, 0, 0);                                    \
        }                                                                                  \
    } while (0)

#define CHECK_EQ(a, b)                                                                     \
    do {                                                                                   \
        long long va_ = (long long)(a);                                                    \
        long long vb_ = (long long)(b);                                                    \
        test_checks++;                                                                     \
        if (va_ != vb_) {                                                                  \
            test_fail(__FILE__, __LINE__, #a " == " #b, va_, vb_);                         \
        }                                                                                  \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                              \
    do {                                                                                   \
        long long va_ = (long long)(a);                                                    \
        long long vb_ = (long long)(b);                                                    \
        test_checks++;                                                                     \
        if (va_ - vb_ > (tol) || vb_ - va_ > (tol)) {                                      \
            test_fail(__FILE__, __LINE__, #a " ~= " #b " (tol " #tol ")", va_, vb_);       \
        }                                                                                  \
    } while (0)

/* Runs one test function; one that made no check counts as a failure. */
void test_run(const char *name, void (*fn)(void));
#define RUN(fn) test_run(#fn, fn)

/* main's return value: 1 if any check failed or no check ran at all. */
int test_result(void);

#endif
