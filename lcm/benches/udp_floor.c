/*
 * udp_floor: the kernel floor under scripts/bench-lcm's round trip, with no LCM at all.
 *
 *   udp_floor pong GROUP PORT [shared]          echoes every message arriving on PORT to PORT+1
 *   udp_floor ping GROUP PORT SIZE N [shared]   sends N messages of SIZE bytes to PORT, each
 *                                               after the previous echo came back on PORT+1;
 *                                               prints p50/p90 in us
 *
 * With `shared` (on both sides) both directions use PORT, as LCM does: each side then also
 * receives its own datagrams and drops them the cheapest way (peek one byte, zero-length
 * receive), which is the floor for LCM's one-port semantics.
 *
 * A SIZE-byte message goes out as the datagrams liblcm (and our `lcm`) would send for channel
 * "PING": one of 8 + 5 + SIZE bytes if that fits 65507, else fragments of 20 + 65487 bytes
 * (fragment 0 also carries the 5-byte channel), so the kernel moves exactly the same bytes.
 * Everything else is the least any implementation must do: one sendmsg per datagram straight
 * from the message buffer, one recv per datagram straight into place, a blocking receive thread
 * (the caller's), and (without `shared`) no own-echo traffic.
 * Same sockets as liblcm: IP_MULTICAST_LOOP, ttl 0, SO_REUSEADDR, bound to GROUP:PORT.
 *
 * Run it inside the benchmark's private network namespace only (scripts/bench-lcm does).
 * Build: gcc -O2 -Wall udp_floor.c -o udp_floor
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#define SHORT_MAX 65507 /* whole datagram */
#define FRAG_DATA 65487
#define FRAG_HDR 20
#define CHANNEL_NUL 5 /* "PING\0" */

static void die(const char *what)
{
    perror(what);
    exit(2);
}

/* This side's tag in byte 0 of every datagram it sends; 0 unless `shared`. */
static char me;

/* With `shared`: dequeues, uncopied, every datagram at the head of the queue that we sent. */
static void drop_own(int rx)
{
    while (me) {
        char h[1];
        struct iovec iov = {h, 1};
        struct msghdr m = {.msg_iov = &iov, .msg_iovlen = 1};
        if (recvmsg(rx, &m, MSG_PEEK) != 1)
            die("peek");
        if (h[0] != me)
            return;
        struct msghdr z = {0};
        if (recvmsg(rx, &z, 0) < 0)
            die("recvmsg");
    }
}

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static int send_socket(struct in_addr group)
{
    int s = socket(AF_INET, SOCK_DGRAM, 0);
    unsigned char ttl = 0, loop = 1;
    struct ip_mreq mr = {.imr_multiaddr = group, .imr_interface.s_addr = htonl(INADDR_ANY)};
    if (s < 0 || setsockopt(s, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, 1) ||
        setsockopt(s, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, 1) ||
        setsockopt(s, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mr, sizeof mr))
        die("send socket");
    return s;
}

static int recv_socket(struct in_addr group, int port)
{
    int s = socket(AF_INET, SOCK_DGRAM, 0), one = 1;
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_addr = group, .sin_port = htons(port)};
    struct ip_mreq mr = {.imr_multiaddr = group, .imr_interface.s_addr = htonl(INADDR_ANY)};
    if (s < 0 || setsockopt(s, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) ||
        bind(s, (struct sockaddr *)&a, sizeof a) ||
        setsockopt(s, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mr, sizeof mr))
        die("recv socket");
    return s;
}

/* Datagram sizes (header part, payload part) of a message, as liblcm frames it. */
static int plan(long size, long *hdr, long *body)
{
    if (8 + CHANNEL_NUL + size <= SHORT_MAX) {
        hdr[0] = 8 + CHANNEL_NUL;
        body[0] = size;
        return 1;
    }
    int n = 0;
    long left = size, first = FRAG_DATA - CHANNEL_NUL;
    hdr[n] = FRAG_HDR + CHANNEL_NUL;
    body[n] = left < first ? left : first;
    left -= body[n++];
    while (left > 0) {
        hdr[n] = FRAG_HDR;
        body[n] = left < FRAG_DATA ? left : FRAG_DATA;
        left -= body[n++];
    }
    return n;
}

/* Sends one message of n datagrams; every header part carries the message size at bytes 8..12
 * (where LCM's fragment header has msg_size), which is all the pong needs to know. */
static void send_msg(int s, struct sockaddr_in *to, char *msg, long size, int n, long *hdr, long *body)
{
    char h[FRAG_HDR + CHANNEL_NUL] = {0};
    h[0] = me;
    uint32_t sz = htonl((uint32_t)size);
    memcpy(h + 8, &sz, 4);
    long off = 0;
    for (int i = 0; i < n; i++) {
        struct iovec iov[2] = {{h, hdr[i]}, {msg + off, body[i]}};
        struct msghdr m = {.msg_name = to, .msg_namelen = sizeof *to, .msg_iov = iov, .msg_iovlen = 2};
        if (sendmsg(s, &m, 0) != hdr[i] + body[i])
            die("sendmsg");
        off += body[i];
    }
}

/* Receives one message's n datagrams straight into place; returns its first 8 bytes. */
static uint64_t recv_msg(int s, char *msg, int n, long *hdr, long *body)
{
    char h[FRAG_HDR + CHANNEL_NUL];
    long off = 0;
    for (int i = 0; i < n; i++) {
        drop_own(s);
        struct iovec iov[2] = {{h, hdr[i]}, {msg + off, body[i]}};
        struct msghdr m = {.msg_iov = iov, .msg_iovlen = 2};
        if (recvmsg(s, &m, 0) != hdr[i] + body[i])
            die("recvmsg (unexpected datagram size)");
        off += body[i];
    }
    uint64_t seq;
    memcpy(&seq, msg, 8);
    return seq;
}

static int cmp(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    if (argc < 4)
        return fprintf(stderr, "usage: udp_floor pong|ping GROUP PORT [SIZE N]\n"), 2;
    struct in_addr group;
    if (!inet_aton(argv[2], &group))
        return fprintf(stderr, "bad group\n"), 2;
    int port = atoi(argv[3]), ping = !strcmp(argv[1], "ping");
    int shared = !strcmp(argv[argc - 1], "shared");
    if (shared)
        me = ping ? 'P' : 'Q';
    long size = ping && argc > 4 ? atol(argv[4]) : 0, count = ping && argc > 5 ? atol(argv[5]) : 0;
    int tx = send_socket(group);
    int rx = recv_socket(group, ping && !shared ? port + 1 : port);
    struct sockaddr_in to = {.sin_family = AF_INET, .sin_addr = group,
                             .sin_port = htons(ping || shared ? port : port + 1)};
    long hdr[8], body[8];
    char *msg = calloc(1, 300000);
    if (!msg)
        die("calloc");
    if (!ping) {
        printf("READY\n");
        fflush(stdout);
        for (;;) {
            drop_own(rx);
            char h[12];
            struct iovec iov = {h, sizeof h};
            struct msghdr m = {.msg_iov = &iov, .msg_iovlen = 1};
            if (recvmsg(rx, &m, MSG_PEEK) != sizeof h)
                die("peek");
            uint32_t sz;
            memcpy(&sz, h + 8, 4);
            long msg_size = ntohl(sz);
            if (msg_size < 8 || msg_size > 250000)
                return fprintf(stderr, "udp_floor: bad size\n"), 2;
            int n = plan(msg_size, hdr, body);
            recv_msg(rx, msg, n, hdr, body);
            send_msg(tx, &to, msg, msg_size, n, hdr, body);
        }
    }
    if (size < 8 || size > 250000)
        return fprintf(stderr, "udp_floor: SIZE must be 8..250000\n"), 2;
    int n = plan(size, hdr, body);
    int64_t *rtt = malloc(sizeof(int64_t) * count);
    if (!rtt || count <= 0)
        die("count");
    for (long i = -100; i < count; i++) { /* 100 warm-up round trips */
        uint64_t seq = (uint64_t)i + 1000;
        memcpy(msg, &seq, 8);
        int64_t t0 = now_ns();
        send_msg(tx, &to, msg, size, n, hdr, body);
        if (recv_msg(rx, msg, n, hdr, body) != seq)
            return fprintf(stderr, "udp_floor: wrong echo\n"), 1;
        if (i >= 0)
            rtt[i] = now_ns() - t0;
    }
    qsort(rtt, count, sizeof *rtt, cmp);
    double p50 = rtt[(long)(0.5 * (count - 1) + 0.5)] / 1e3, p90 = rtt[(long)(0.9 * (count - 1) + 0.5)] / 1e3;
    const char *name = shared ? "floor_shared" : "floor";
    printf("%s size=%ld count=%ld rtt_us p50=%.1f p90=%.1f\n", name, size, count, p50, p90);
    printf("{\"impl\":\"%s\",\"mode\":\"ping\",\"size\":%ld,\"count\":%ld,\"p50_us\":%.1f,\"p90_us\":%.1f}\n",
           name, size, count, p50, p90);
    return 0;
}
