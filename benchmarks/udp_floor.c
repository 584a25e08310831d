/* The machine's floor over UDP: a plain C loop exchanging datagrams with a plain C server.
 *
 *     udp_floor serve SIZE [busy]
 *     udp_floor loop RATE_HZ SECONDS PORT SIZE BUDGET
 *
 * serve binds a free UDP port on 127.0.0.1, prints "port=N" and answers every datagram
 * with the same bytes, sleeping in recv or, with "busy", spinning on a non-blocking
 * socket. It does no work, so what the loop measures is the machine: scheduling, waking
 * the server, the loopback stack.
 *
 * loop keeps the rules of modelfree's runners against a plant server, with nothing to
 * compute: absolute deadlines t0 + k / RATE (time zero at the end of cycle 0); spin to
 * the deadline; wait up to BUDGET periods (benchmarks/engine.py passes the UDP backend's
 * default reply budget) for the reply numbered as expected, discarding any other; send the next request, numbered one
 * on. A cycle whose reply did not come in time is unanswered, and skipped. A cycle is
 * missed when it ends after the next deadline; after a miss (or an unanswered wait that
 * ran past it) the cycles whose deadlines passed are skipped, and one request numbered
 * past them stands for the backend's HOLD. Datagrams are SIZE bytes (modelfree's STEP),
 * the first 8 the number. Prints one line of key=value pairs (times in us).
 */
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "floor.h"

#define LARGEST 65536
#define SMALLEST 8     /* the request's number */
#define DATAGRAM 65507 /* the most a UDP datagram over IPv4 carries */

static struct sockaddr_in loopback(int port) {
    struct sockaddr_in address;
    memset(&address, 0, sizeof address);
    address.sin_family = AF_INET;
    address.sin_port = htons((uint16_t)port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return address;
}

static int serve(long size, int busy) {
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    char *buffer = malloc(LARGEST);
    struct sockaddr_in address = loopback(0);
    socklen_t length = sizeof address;
    if (buffer == NULL || fd < 0 || bind(fd, (struct sockaddr *)&address, sizeof address) != 0 ||
        getsockname(fd, (struct sockaddr *)&address, &length) != 0) {
        perror("udp_floor serve");
        return 1;
    }
    if (busy) fcntl(fd, F_SETFL, O_NONBLOCK);
    printf("port=%d\n", ntohs(address.sin_port));
    fflush(stdout);
    for (;;) {
        struct sockaddr_in client;
        socklen_t client_length = sizeof client;
        ssize_t got = recvfrom(fd, buffer, LARGEST, 0, (struct sockaddr *)&client,
                               &client_length);
        if (got < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
            perror("udp_floor serve");
            return 1;
        }
        if (got >= size) sendto(fd, buffer, (size_t)got, 0, (struct sockaddr *)&client,
                                client_length);
    }
}

static void request(int fd, char *out, long size, uint64_t number) {
    memcpy(out, &number, sizeof number);
    while (send(fd, out, (size_t)size, 0) < 0 && errno == EINTR) {
    }
}

/* Spin up to `budget` s for the reply numbered `expected`: 1 if it came. */
static int reply(int fd, char *in, uint64_t expected, double budget) {
    double end = now() + budget;
    for (;;) {
        ssize_t got = recv(fd, in, LARGEST, 0);
        if (got >= (ssize_t)sizeof expected) {
            uint64_t number;
            memcpy(&number, in, sizeof number);
            if (number == expected) return 1;
        } else if (now() >= end) {
            return 0;
        }
    }
}

static int loop(double rate, double seconds, int port, long size, double budget) {
    double period = 1.0 / rate;
    long cycles = (long)(rate * seconds + 0.5);
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in address = loopback(port);
    if (fd < 0 || connect(fd, (struct sockaddr *)&address, sizeof address) != 0) {
        perror("udp_floor loop");
        return 1;
    }
    fcntl(fd, F_SETFL, O_NONBLOCK);
    char *out = calloc((size_t)size, 1), *in = malloc(LARGEST);
    double *lateness = malloc(sizeof(double) * (size_t)cycles);
    double *cost = malloc(sizeof(double) * (size_t)cycles);
    if (out == NULL || in == NULL || lateness == NULL || cost == NULL) {
        perror("udp_floor loop");
        return 1;
    }
    long executed = 0, missed = 0, skipped = 0, unanswered = 0, k = 0;
    uint64_t expected = 0;
    double t0 = now();
    while (k < cycles) {
        double deadline = t0 + (double)k * period, wake, end;
        while ((wake = now()) < deadline) {
        }
        int late;
        long first;
        if (k > 0 && !reply(fd, in, expected, budget * period)) {
            unanswered++;
            first = k;
            end = now();
            late = end > deadline + period;
        } else {
            request(fd, out, size, ++expected);
            end = now();
            late = k > 0 && end > deadline + period;
            if (k == 0) t0 = end;
            lateness[executed] = wake - deadline;
            cost[executed++] = end - wake;
            missed += late;
            first = k + 1;
        }
        k = late ? (long)((end - t0) / period) + 1 : k + 1;
        if (k > cycles) k = cycles;
        if (k > first) {
            skipped += k - first;
            expected += (uint64_t)(k - first);
            request(fd, out, size, expected);
        }
    }
    sort_values(lateness, executed);
    sort_values(cost, executed);
    printf("cycles=%ld missed=%ld skipped=%ld unanswered=%ld lateness_p99=%.2f cost_p50=%.2f\n",
           executed, missed, skipped, unanswered, 1e6 * percentile(lateness, executed, 99.0),
           1e6 * percentile(cost, executed, 50.0));
    free(out);
    free(in);
    free(lateness);
    free(cost);
    return 0;
}

static int usage(void) {
    fprintf(stderr, "usage: udp_floor serve SIZE [busy] | udp_floor loop RATE_HZ SECONDS PORT "
                    "SIZE BUDGET (SIZE: %d to %d bytes; RATE_HZ, SECONDS, BUDGET > 0)\n",
            SMALLEST, DATAGRAM);
    return 2;
}

int main(int argc, char **argv) {
    long size = argc >= 3 ? atol(argv[argc == 7 ? 5 : 2]) : 0;
    if (size < SMALLEST || size > DATAGRAM) return usage();
    if ((argc == 3 || argc == 4) && strcmp(argv[1], "serve") == 0)
        return serve(size, argc == 4 && strcmp(argv[3], "busy") == 0);
    if (argc == 7 && strcmp(argv[1], "loop") == 0 && atof(argv[2]) > 0.0 && atof(argv[3]) > 0.0 &&
        atof(argv[6]) > 0.0)
        return loop(atof(argv[2]), atof(argv[3]), atoi(argv[4]), size, atof(argv[6]));
    return usage();
}
