/* A bounded random/mutation driver for LLVMFuzzerTestOneInput, for builds
 * without clang's libFuzzer (plain gcc). No coverage feedback: it mutates
 * a built-in seed corpus of valid requests (bit flips, byte changes,
 * inserts, deletes, splices, op-header tweaks) and also feeds pure random
 * inputs. Runs for --seconds S (default 10) or --runs N, from --seed X;
 * any abort or sanitizer report ends the process non-zero, which fails
 * the ctest, and the input that did it is written to ./crash-fuzz_rtu
 * (replay it with --replay FILE). --corpus DIR adds DIR's files to the
 * seeds (each is run once, then mutated). --write-corpus DIR writes the
 * built-in seeds as files (for libFuzzer). */
#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lampnode/eeprom.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define MAX_INPUT 1024u

static const uint8_t *current;
static size_t current_len;

static void dump_current(void)
{
    /* async-signal-safe: open/write/close only */
    int fd = open("crash-fuzz_rtu", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0 && current != NULL) {
        ssize_t w = write(fd, current, current_len);
        (void)w;
        close(fd);
    }
    static const char msg[] = "fuzz_rtu: failing input written to ./crash-fuzz_rtu\n";
    ssize_t w2 = write(2, msg, sizeof msg - 1u);
    (void)w2;
}

static void on_abort(int sig)
{
    dump_current();
    signal(sig, SIG_DFL);
    raise(sig);
}

/* Weak: resolves to NULL where no sanitizer runtime is linked in. */
void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

static int run_one(const uint8_t *d, size_t n)
{
    current = d;
    current_len = n;
    return LLVMFuzzerTestOneInput(d, n);
}

static int replay(const char *path)
{
    static uint8_t d[1u << 16];
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "cannot read %s\n", path);
        return 1;
    }
    size_t n = fread(d, 1, sizeof d, f);
    fclose(f);
    run_one(d, n);
    printf("fuzz_rtu: replayed %zu bytes, no crash\n", n);
    return 0;
}

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;

static uint64_t rnd(void)
{
    /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 0x2545F4914F6CDD1Dull;
}

static size_t below(size_t n)
{
    return n == 0u ? 0u : (size_t)(rnd() % n);
}

typedef struct seed {
    uint8_t d[MAX_INPUT];
    size_t n;
} seed_t;

#define MAX_SEEDS 4096
static seed_t seeds[MAX_SEEDS];
static int n_seeds;

/* Seed = flags, then "op 3" PDUs (valid requests), with time advances. */
static void add_seed(uint8_t flags, const uint8_t *const *pdus, const size_t *lens, int count)
{
    seed_t *s = &seeds[n_seeds++];
    s->n = 0;
    s->d[s->n++] = flags;
    for (int k = 0; k < count; k++) {
        size_t n = lens[k];
        s->d[s->n++] = (uint8_t)(((n - 1u) << 2) | 3u); /* op 3, even n-1: unit 1 */
        memcpy(s->d + s->n, pdus[k], n);
        s->n += n;
        s->d[s->n++] = (uint8_t)((50u << 2) | 2u); /* 50 ms */
    }
}

static void build_seeds(void)
{
    static const uint8_t rd_h[] = {0x03, 0x00, 0x00, 0x00, 0x1A};
    static const uint8_t rd_i[] = {0x04, 0x00, 0x00, 0x00, 0x14};
    static const uint8_t wr_1[] = {0x06, 0x00, 0x05, 0x07, 0xD0};
    static const uint8_t commit[] = {0x06, 0x00, 0x09, 0x00, 0x01};
    static const uint8_t wr_n[] = {0x10, 0x00, 0x00, 0x00, 0x0A, 0x14, 0x80, 0x00, 0xFF, 0x00,
                                   0x01, 0x00, 0x00, 0x10, 0x00, 0x20, 0x07, 0xD0, 0x00, 0x64,
                                   0x13, 0x88, 0x4E, 0x20, 0x00, 0x05};
    static const uint8_t echo[] = {0x08, 0x00, 0x00, 0x12, 0x34};
    static const uint8_t ctrl[] = {0x06, 0x00, 0x0C, 0x00, 0x0F};
    static const uint8_t wd[] = {0x06, 0x00, 0x0A, 0x00, 0x20};
    static const uint8_t bad[] = {0x2B, 0x0E, 0x01, 0x00};
    const uint8_t *const a[] = {rd_h, rd_i, wr_1, commit, rd_i};
    const size_t al[] = {sizeof rd_h, sizeof rd_i, sizeof wr_1, sizeof commit, sizeof rd_i};
    add_seed(0x00, a, al, 5);
    add_seed(0x01, a, al, 5);
    const uint8_t *const b[] = {wr_n, rd_i, ctrl, echo, bad};
    const size_t bl[] = {sizeof wr_n, sizeof rd_i, sizeof ctrl, sizeof echo, sizeof bad};
    add_seed(0x0B, b, bl, 5);
    const uint8_t *const c[] = {wd, commit, rd_i};
    const size_t cl[] = {sizeof wd, sizeof commit, sizeof rd_i};
    add_seed(0x02, c, cl, 3);
    /* A saved EEPROM image and motors powered up far from home (flags bit2). */
    {
        seed_t *e = &seeds[n_seeds++];
        ln_settings_t st;
        ln_settings_defaults(&st);
        st.watchdog_ms = 40;
        st.motor_speed = 65535;
        st.motor_accel = 65535;
        e->n = 0;
        e->d[e->n++] = 0x04;
        ln_settings_encode(&st, e->d + e->n);
        e->n += LN_EEPROM_IMAGE_SIZE;
        static const int32_t start[LN_MOTOR_COUNT] = {40000000, -5, 1000, 0, 123456};
        for (int m = 0; m < LN_MOTOR_COUNT; m++) {
            uint32_t v = (uint32_t)(start[m] + 1000000000);
            for (int byte = 0; byte < 4; byte++) {
                e->d[e->n++] = (uint8_t)(v >> (8 * byte));
            }
        }
        e->d[e->n++] = (uint8_t)((4u << 2) | 3u); /* commit 1 */
        memcpy(e->d + e->n, commit, sizeof commit);
        e->n += sizeof commit;
        for (int k = 0; k < 8; k++) {
            e->d[e->n++] = (uint8_t)((16u << 2) | 2u);
        }
        e->d[e->n++] = (uint8_t)((4u << 2) | 3u);
        memcpy(e->d + e->n, rd_i, sizeof rd_i);
        e->n += sizeof rd_i;
    }
    /* Raw-byte seeds: a whole framed request as op 0 (01 03 0000 0001 CRC). */
    seed_t *s = &seeds[n_seeds++];
    const uint8_t raw[] = {0x00, (7u << 2) | 0u, 0x01, 0x03, 0x00, 0x00, 0x00, 0x01, 0x84, 0x0A,
                           (20u << 2) | 1u};
    memcpy(s->d, raw, sizeof raw);
    s->n = sizeof raw;
}

/* Adds every file of DIR (the committed, libFuzzer-minimised corpus) as a seed:
 * mutation then starts from inputs that reach deep. Longer files are cut. */
static int load_corpus(const char *dir)
{
    DIR *d = opendir(dir);
    if (d == NULL) {
        fprintf(stderr, "fuzz_rtu: cannot read corpus %s\n", dir);
        return 1;
    }
    int loaded = 0;
    const struct dirent *e;
    while ((e = readdir(d)) != NULL && n_seeds < MAX_SEEDS) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        FILE *f = e->d_name[0] == '.' ? NULL : fopen(path, "rb");
        if (f == NULL) {
            continue;
        }
        seed_t *s = &seeds[n_seeds];
        s->n = fread(s->d, 1, MAX_INPUT, f);
        fclose(f);
        if (s->n > 0u) {
            n_seeds++;
            loaded++;
        }
    }
    closedir(d);
    printf("fuzz_rtu: %d corpus inputs from %s\n", loaded, dir);
    return 0;
}

static void mutate(uint8_t *d, size_t *n)
{
    int rounds = 1 + (int)below(8);
    for (int r = 0; r < rounds; r++) {
        size_t len = *n;
        switch (below(7)) {
        case 0: /* flip a bit */
            if (len) {
                d[below(len)] ^= (uint8_t)(1u << below(8));
            }
            break;
        case 1: /* random byte */
            if (len) {
                d[below(len)] = (uint8_t)rnd();
            }
            break;
        case 2: /* interesting byte */
            if (len) {
                static const uint8_t v[] = {0x00, 0x01, 0x7F, 0x80, 0xFF, 0x7D, 0x7E, 0x7B, 0x10};
                d[below(len)] = v[below(sizeof v)];
            }
            break;
        case 3: /* insert */
            if (len < MAX_INPUT) {
                size_t at = below(len + 1u);
                memmove(d + at + 1, d + at, len - at);
                d[at] = (uint8_t)rnd();
                (*n)++;
            }
            break;
        case 4: /* delete */
            if (len > 1u) {
                size_t at = below(len);
                memmove(d + at, d + at + 1, len - at - 1u);
                (*n)--;
            }
            break;
        case 5: { /* splice from another seed */
            const seed_t *o = &seeds[below((size_t)n_seeds)];
            size_t from = below(o->n);
            size_t cnt = below(o->n - from + 1u);
            size_t at = below(len + 1u);
            if (len + cnt <= MAX_INPUT) {
                memmove(d + at + cnt, d + at, len - at);
                memcpy(d + at, o->d + from, cnt);
                *n += cnt;
            }
            break;
        }
        default: /* duplicate a chunk (back-to-back frames) */
            if (len > 2u && len * 2u <= MAX_INPUT) {
                size_t from = below(len);
                size_t cnt = below(len - from + 1u);
                memcpy(d + len, d + from, cnt);
                *n += cnt;
            }
            break;
        }
    }
}

static int write_corpus(const char *dir)
{
    for (int k = 0; k < n_seeds; k++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/seed%02d", dir, k);
        FILE *f = fopen(path, "wb");
        if (f == NULL || fwrite(seeds[k].d, 1, seeds[k].n, f) != seeds[k].n) {
            fprintf(stderr, "cannot write %s\n", path);
            return 1;
        }
        fclose(f);
    }
    return 0;
}

int main(int argc, char **argv)
{
    double seconds = 10.0;
    unsigned long runs = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--seconds") == 0) {
            seconds = strtod(argv[i + 1], NULL);
        } else if (strcmp(argv[i], "--runs") == 0) {
            runs = strtoul(argv[i + 1], NULL, 10);
        } else if (strcmp(argv[i], "--seed") == 0) {
            rng_state ^= strtoull(argv[i + 1], NULL, 0) * 0x9E3779B97F4A7C15ull;
        } else if (strcmp(argv[i], "--write-corpus") == 0) {
            build_seeds();
            return write_corpus(argv[i + 1]);
        }
    }
    signal(SIGABRT, on_abort);
    signal(SIGSEGV, on_abort);
    if (__sanitizer_set_death_callback != NULL) {
        __sanitizer_set_death_callback(dump_current);
    }
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--replay") == 0) {
            return replay(argv[i + 1]);
        }
    }
    build_seeds();
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--corpus") == 0 && load_corpus(argv[i + 1]) != 0) {
            return 1;
        }
    }
    for (int k = 0; k < n_seeds; k++) {
        run_one(seeds[k].d, seeds[k].n);
    }
    struct timespec t0, t;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    static uint8_t buf[MAX_INPUT * 2];
    unsigned long done = 0;
    for (;;) {
        size_t n;
        if (below(8) == 0u) { /* pure random */
            n = 1u + below(300);
            for (size_t k = 0; k < n; k++) {
                buf[k] = (uint8_t)rnd();
            }
        } else {
            const seed_t *s = &seeds[below((size_t)n_seeds)];
            memcpy(buf, s->d, s->n);
            n = s->n;
            mutate(buf, &n);
        }
        run_one(buf, n);
        done++;
        if (runs != 0u) {
            if (done >= runs) {
                break;
            }
        } else if ((done & 255u) == 0u) {
            clock_gettime(CLOCK_MONOTONIC, &t);
            double el = (double)(t.tv_sec - t0.tv_sec) + (double)(t.tv_nsec - t0.tv_nsec) * 1e-9;
            if (el >= seconds) {
                break;
            }
        }
    }
    printf("fuzz_rtu: %lu inputs, no crash\n", done);
    return 0;
}
