/* The machine's floor for a fixed-rate loop: a plain C busy-spin loop on CLOCK_MONOTONIC.
 *
 *     floor RATE_HZ SECONDS
 *
 * Deadlines are absolute, t0 + k / RATE, as in modelfree's runners, and it keeps their
 * rules: a cycle is missed when it ends after the next deadline, and after a miss the
 * cycles whose deadlines have passed are skipped. Each cycle spins to its deadline and
 * does nothing else, so what it measures is the scheduling of this thread: lateness is
 * wake-up time minus deadline. Prints one line of key=value pairs (times in us).
 */
#include <stdio.h>
#include <stdlib.h>

#include "floor.h"

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: floor RATE_HZ SECONDS\n");
        return 2;
    }
    double period = 1.0 / atof(argv[1]);
    long cycles = (long)(atof(argv[1]) * atof(argv[2]) + 0.5);
    double *lateness = malloc(sizeof(double) * (size_t)cycles);
    long executed = 0, missed = 0, skipped = 0, k = 0;
    double t0 = now();
    while (k < cycles) {
        double deadline = t0 + (double)k * period;
        double wake;
        while ((wake = now()) < deadline) {
        }
        lateness[executed++] = wake - deadline;
        double end = now();
        if (end > deadline + period) {
            missed++;
            long next = (long)((end - t0) / period) + 1;
            if (next > cycles) next = cycles;
            skipped += next - (k + 1);
            k = next;
        } else {
            k++;
        }
    }
    sort_values(lateness, executed);
    printf("cycles=%ld missed=%ld skipped=%ld lateness_p50=%.2f lateness_p99=%.2f "
           "lateness_p999=%.2f lateness_max=%.2f\n",
           executed, missed, skipped, 1e6 * percentile(lateness, executed, 50.0),
           1e6 * percentile(lateness, executed, 99.0), 1e6 * percentile(lateness, executed, 99.9),
           1e6 * lateness[executed - 1]);
    free(lateness);
    return 0;
}
