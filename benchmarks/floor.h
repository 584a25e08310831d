/* What the C floors share: the clock and the percentiles of their figures. */
#ifndef MODELFREE_FLOOR_H
#define MODELFREE_FLOOR_H

#include <stdlib.h>
#include <time.h>

/* CLOCK_MONOTONIC in seconds, the clock of the runners' time.perf_counter. */
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int ascending(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Sort n values in place, for percentile. */
static void sort_values(double *values, long n) {
    qsort(values, (size_t)n, sizeof(double), ascending);
}

/* The q-th percentile (0-100) of n sorted values, interpolated as numpy's default. */
static double percentile(const double *sorted, long n, double q) {
    if (n == 0) return 0.0;
    double rank = q / 100.0 * (double)(n - 1);
    long low = (long)rank;
    long high = low + 1 < n ? low + 1 : low;
    return sorted[low] + (rank - (double)low) * (sorted[high] - sorted[low]);
}

#endif
