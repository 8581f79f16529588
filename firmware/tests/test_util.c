#include "test_util.h"

int test_failures;
int test_checks;

void test_fail(const char *file, int line, const char *what, long long a, long long b)
{
    test_failures++;
    printf("FAIL %s:%d: %s (got %lld, expected %lld)\n", file, line, what, a, b);
}

void test_run(const char *name, void (*fn)(void))
{
    printf("-- %s\n", name);
    int before = test_checks;
    fn();
    if (test_checks == before) {
        test_failures++;
        printf("FAIL %s: ran no check\n", name);
    }
}

int test_result(void)
{
    printf("%d checks, %d failures\n", test_checks, test_failures);
    if (test_checks == 0) {
        printf("FAIL: this executable ran no check\n");
        return 1;
    }
    return test_failures == 0 ? 0 : 1;
}
