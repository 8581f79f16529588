/* Self-test of the harness: built twice. Without LN_SELFTEST_RUN_EMPTY it runs
 * no check at all; with it, one test function that checks nothing beside one
 * that passes. ctest expects both to exit non-zero and say why: a test
 * executable that proves nothing must not pass. */
#include "test_util.h"

#ifdef LN_SELFTEST_RUN_EMPTY
static void checks_nothing(void)
{
}

static void checks_something(void)
{
    CHECK_EQ(1 + 1, 2);
}
#endif

int main(void)
{
#ifdef LN_SELFTEST_RUN_EMPTY
    RUN(checks_something);
    RUN(checks_nothing);
#endif
    return test_result();
}
