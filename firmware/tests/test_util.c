#include "test_util.h"

int test_failures;
int test_checks;

void test_fail(const char *file, int line, const char *what, long long a, long long b)
{
    test_failures++;
    printf("FAIL %s:%d: %s (got %lld, expected %lld)\n", file, line, what, a, b);
}

int test_result(void)
{
    printf("%d checks, %d failures\n", test_checks, test_failures);
    return test_failures == 0 ? 0 : 1;
}
