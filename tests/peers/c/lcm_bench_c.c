/*
 * lcm_bench_c: the official-liblcm side of scripts/bench-lcm, mirroring the CLI and output of the
 * Rust `lcm-bench` so the two can be run and compared line for line.
 *
 *   lcm_bench_c pong  [--url URL] [--in PING] [--out PONG]
 *       Echoes every message received on PING back on PONG, forever (until killed).
 *   lcm_bench_c ping  [--url URL] [--in PONG] [--out PING] --size B --count N [--warmup W]
 *       Sends N messages of B bytes one at a time, each after the previous echo came back,
 *       and prints the round-trip-time percentiles in microseconds, then one JSON line.
 *   lcm_bench_c flood [--url URL] [--size B] [--seconds S]
 *       Finds the highest rate at which every B-byte (default 100) message published on one
 *       lcm_t is received by a second lcm_t in the same process (subscription queue unlimited),
 *       doubling the rate until a loss and then bisecting. Prints the rate, then one JSON line.
 *
 * Build: gcc -O2 -I$HSC_LCM_INCLUDE lcm_bench_c.c -L$HSC_LCM_LIB -llcm -lpthread -o lcm_bench_c
 * Why a separate C program: the comparison is against liblcm itself, not its Python wrapper.
 */
#define _GNU_SOURCE
#include <lcm/lcm.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define DEFAULT_URL "udpm://239.255.76.67:7667?ttl=0"

typedef struct {
    const char *url;
    const char *in;
    const char *out;
    long size;
    long count;
    long warmup;
    double seconds;
} options_t;

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void die(const char *msg)
{
    fprintf(stderr, "lcm_bench_c: %s\n", msg);
    exit(2);
}

static void parse_args(int argc, char **argv, options_t *o, const char *def_in, const char *def_out)
{
    o->url = getenv("LCM_DEFAULT_URL") ? getenv("LCM_DEFAULT_URL") : DEFAULT_URL;
    o->in = def_in;
    o->out = def_out;
    o->size = 100;
    o->count = 10000;
    o->warmup = 100;
    o->seconds = 0.5;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (i + 1 >= argc)
            die("every option takes a value");
        const char *v = argv[++i];
        if (!strcmp(a, "--url"))
            o->url = v;
        else if (!strcmp(a, "--in"))
            o->in = v;
        else if (!strcmp(a, "--out"))
            o->out = v;
        else if (!strcmp(a, "--size"))
            o->size = atol(v);
        else if (!strcmp(a, "--count"))
            o->count = atol(v);
        else if (!strcmp(a, "--warmup"))
            o->warmup = atol(v);
        else if (!strcmp(a, "--seconds"))
            o->seconds = atof(v);
        else
            die("unknown option (see the comment at the top of lcm_bench_c.c)");
    }
    if (o->size < 0 || o->count <= 0 || o->warmup < 0 || o->seconds <= 0)
        die("--size, --count, --warmup and --seconds must be positive");
}

/* ---- pong ---------------------------------------------------------------------------------- */

typedef struct {
    lcm_t *lcm;
    const char *out;
} pong_ctx_t;

static void on_ping(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    pong_ctx_t *ctx = user;
    lcm_publish(ctx->lcm, ctx->out, rbuf->data, rbuf->data_size);
}

static int run_pong(const options_t *o)
{
    lcm_t *lcm = lcm_create(o->url);
    if (!lcm)
        die("lcm_create failed");
    pong_ctx_t ctx = {lcm, o->out};
    lcm_subscription_t *sub = lcm_subscribe(lcm, o->in, on_ping, &ctx);
    lcm_subscription_set_queue_capacity(sub, 0);
    printf("READY\n");
    fflush(stdout);
    for (;;)
        lcm_handle(lcm);
    return 0;
}

/* ---- ping ---------------------------------------------------------------------------------- */

typedef struct {
    int got;
    long size;
    int bad;
} ping_ctx_t;

static void on_pong(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    ping_ctx_t *ctx = user;
    if (rbuf->data_size != (uint32_t)ctx->size)
        ctx->bad++;
    ctx->got = 1;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static double percentile_us(const int64_t *sorted_ns, long n, double p)
{
    long idx = (long)(p * (double)(n - 1) + 0.5);
    if (idx >= n)
        idx = n - 1;
    return (double)sorted_ns[idx] / 1000.0;
}

static int run_ping(const options_t *o)
{
    lcm_t *lcm = lcm_create(o->url);
    if (!lcm)
        die("lcm_create failed");
    ping_ctx_t ctx = {0, o->size, 0};
    lcm_subscription_t *sub = lcm_subscribe(lcm, o->in, on_pong, &ctx);
    lcm_subscription_set_queue_capacity(sub, 0);
    uint8_t *payload = calloc((size_t)o->size + 1, 1);
    int64_t *rtt = calloc((size_t)o->count, sizeof(int64_t));
    if (!payload || !rtt)
        die("out of memory");
    for (long i = 0; i < o->size; i++)
        payload[i] = (uint8_t)(i * 7 % 251);

    long timeouts = 0;
    long total = o->warmup + o->count;
    /* The first exchange also waits for the pong process to come up. */
    for (long i = 0; i < total; i++) {
        int64_t t0 = now_ns();
        ctx.got = 0;
        lcm_publish(lcm, o->out, payload, (unsigned)o->size);
        int waited_ms = 0;
        while (!ctx.got) {
            int r = lcm_handle_timeout(lcm, 100);
            if (r < 0)
                die("lcm_handle_timeout failed");
            if (r == 0) {
                waited_ms += 100;
                if (waited_ms >= 1000) {
                    timeouts++; /* a lost datagram: resend this exchange */
                    break;
                }
            }
        }
        if (!ctx.got) {
            if (timeouts > 50)
                die("too many lost round trips");
            i--; /* resend this one */
            continue;
        }
        int64_t dt = now_ns() - t0;
        if (i >= o->warmup)
            rtt[i - o->warmup] = dt;
    }
    qsort(rtt, (size_t)o->count, sizeof(int64_t), cmp_i64);
    double p50 = percentile_us(rtt, o->count, 0.50), p90 = percentile_us(rtt, o->count, 0.90),
           p99 = percentile_us(rtt, o->count, 0.99), p999 = percentile_us(rtt, o->count, 0.999),
           max = (double)rtt[o->count - 1] / 1000.0;
    printf("ping size=%ld count=%ld rtt_us p50=%.1f p90=%.1f p99=%.1f p99.9=%.1f max=%.1f lost=%ld\n",
           o->size, o->count, p50, p90, p99, p999, max, timeouts);
    printf("{\"impl\":\"c\",\"mode\":\"ping\",\"size\":%ld,\"count\":%ld,\"p50_us\":%.1f,\"p90_us\":%.1f,"
           "\"p99_us\":%.1f,\"p999_us\":%.1f,\"max_us\":%.1f,\"lost\":%ld,\"bad_size\":%d}\n",
           o->size, o->count, p50, p90, p99, p999, max, timeouts, ctx.bad);
    free(payload);
    free(rtt);
    lcm_destroy(lcm);
    return ctx.bad ? 1 : 0;
}

/* ---- flood --------------------------------------------------------------------------------- */

typedef struct {
    lcm_t *lcm;
    volatile long received;
    volatile int stop;
} flood_rx_t;

static void on_flood(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)rbuf;
    (void)channel;
    flood_rx_t *rx = user;
    __atomic_add_fetch(&rx->received, 1, __ATOMIC_RELAXED);
}

static void *flood_rx_thread(void *arg)
{
    flood_rx_t *rx = arg;
    while (!__atomic_load_n(&rx->stop, __ATOMIC_RELAXED))
        lcm_handle_timeout(rx->lcm, 50);
    return NULL;
}

/* Publishes `count` messages at `rate_hz`, waits for the receiver to drain, returns received. */
static long flood_trial(lcm_t *tx, flood_rx_t *rx, const uint8_t *payload, long size, double rate_hz,
                        long count)
{
    long before = __atomic_load_n(&rx->received, __ATOMIC_RELAXED);
    int64_t start = now_ns();
    double period_ns = 1e9 / rate_hz;
    for (long i = 0; i < count; i++) {
        int64_t due = start + (int64_t)((double)i * period_ns);
        while (now_ns() < due)
            ;
        lcm_publish(tx, "FLOOD", payload, (unsigned)size);
    }
    /* Drain: stop waiting once nothing new arrived for 200 ms. */
    long last = -1;
    for (;;) {
        struct timespec d = {0, 200 * 1000 * 1000};
        nanosleep(&d, NULL);
        long now = __atomic_load_n(&rx->received, __ATOMIC_RELAXED);
        if (now == last)
            break;
        last = now;
    }
    return last - before;
}

static int run_flood(const options_t *o)
{
    lcm_t *tx = lcm_create(o->url);
    lcm_t *rxl = lcm_create(o->url);
    if (!tx || !rxl)
        die("lcm_create failed");
    flood_rx_t rx = {rxl, 0, 0};
    lcm_subscription_t *sub = lcm_subscribe(rxl, "FLOOD", on_flood, &rx);
    lcm_subscription_set_queue_capacity(sub, 0);
    pthread_t th;
    pthread_create(&th, NULL, flood_rx_thread, &rx);
    uint8_t *payload = calloc((size_t)o->size + 1, 1);
    if (!payload)
        die("out of memory");

    /* Let the receive side finish its self-test before measuring. */
    struct timespec d = {0, 300 * 1000 * 1000};
    nanosleep(&d, NULL);

    double good = 0, bad = 0, rate = 10000;
    long good_sent = 0;
    while (rate <= 4e6) {
        long n = (long)(rate * o->seconds);
        long got = flood_trial(tx, &rx, payload, o->size, rate, n);
        fprintf(stderr, "flood rate=%.0f sent=%ld received=%ld\n", rate, n, got);
        if (got < n) {
            bad = rate;
            break;
        }
        good = rate;
        good_sent = n;
        rate *= 2;
    }
    if (bad > 0 && good > 0) {
        for (int step = 0; step < 6; step++) {
            double mid = (good + bad) / 2;
            long n = (long)(mid * o->seconds);
            long got = flood_trial(tx, &rx, payload, o->size, mid, n);
            fprintf(stderr, "flood rate=%.0f sent=%ld received=%ld\n", mid, n, got);
            if (got < n) {
                bad = mid;
            } else {
                good = mid;
                good_sent = n;
            }
        }
    }
    __atomic_store_n(&rx.stop, 1, __ATOMIC_RELAXED);
    pthread_join(th, NULL);
    printf("flood size=%ld loss_free_rate_hz=%.0f\n", o->size, good);
    printf("{\"impl\":\"c\",\"mode\":\"flood\",\"size\":%ld,\"loss_free_rate_hz\":%.0f,\"sent\":%ld}\n", o->size,
           good, good_sent);
    free(payload);
    lcm_destroy(tx);
    lcm_destroy(rxl);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2)
        die("usage: lcm_bench_c pong|ping|flood [options]");
    options_t o;
    if (!strcmp(argv[1], "pong")) {
        parse_args(argc, argv, &o, "PING", "PONG");
        return run_pong(&o);
    }
    if (!strcmp(argv[1], "ping")) {
        parse_args(argc, argv, &o, "PONG", "PING");
        return run_ping(&o);
    }
    if (!strcmp(argv[1], "flood")) {
        parse_args(argc, argv, &o, "FLOOD", "FLOOD");
        return run_flood(&o);
    }
    die("unknown mode: expected pong, ping or flood");
    return 2;
}
